"""MCU node in lockstep with an in-process executor: checked by value against the pure law."""

from __future__ import annotations

import dataclasses
import math

import pytest
import rclpy
from rclpy.exceptions import InvalidParameterValueException
from rclpy.parameter import Parameter

from ebus_mcu.mcu import (
    FAULT_REQUEST_TIMEOUT,
    default_params_path,
    envelope_nm,
    load_mcu_params,
    zero_torque_deadline_s,
)
from ebus_mcu.mcu_node import McuNode
from ebus_msgs_py.can import matrix
from ebus_msgs_py.canbus import CanReceiver, CanTransmitter
from ebus_msgs_py.ecu_node import cycle_of_stamp
from ebus_msgs_py.io import joint_state
from ebus_msgs_py.topics import (
    CAN_BCU,
    CAN_BMS,
    CAN_MCU,
    CAN_VCU,
    CYCLE_NS,
    CYCLE_S,
    IO_MOTOR,
    IO_MOTOR_TORQUE_CMD,
    MOTOR_CHANNEL,
)

P = load_mcu_params(default_params_path())
SPEED = 100.0  # rad/s: below base speed, full regen
BMS = {
    "BmsFault": 0,
    "SOC": 60.0,
    "PackVoltage": 650.0,
    "PackCurrent": 0.0,
    "MaxChargePower": 120.0,  # kW: binds below the motor envelope at 100 rad/s
    "MaxDischargePower": 400.0,
}
BCU_STATUS = dict.fromkeys(
    (
        "AbsActiveFL",
        "AbsActiveFR",
        "AbsActiveRL",
        "AbsActiveRR",
        "FallbackActive",
        "FaultMcu",
        "FaultVcu",
        "FaultSensorMask",
        "Strategy",
    ),
    0,
) | {"VehicleRefSpeed": 40.0}


class Harness:
    """Plays plant, BCU, BMS and VCU around the MCU node, one lockstep cycle at a time."""

    def __init__(self, ctx, executor, spin, node: McuNode):
        self.executor, self.spin, self.node = executor, spin, node
        self.drv = rclpy.create_node("mcu_test_harness", context=ctx)
        executor.add_node(node)
        executor.add_node(self.drv)
        self.pubs = {
            t.name: self.drv.create_publisher(t.msg_class, t.relative, t.qos_profile)
            for t in (IO_MOTOR, CAN_BCU, CAN_BMS, CAN_VCU)
        }
        self.cmds: dict[int, float] = {}
        self.status: list[bytes] = []
        self.drv.create_subscription(
            IO_MOTOR_TORQUE_CMD.msg_class,
            IO_MOTOR_TORQUE_CMD.relative,
            lambda m: self.cmds.__setitem__(cycle_of_stamp(m.header.stamp), m.effort[0]),
            IO_MOTOR_TORQUE_CMD.qos_profile,
        )
        self.drv.create_subscription(
            CAN_MCU.msg_class,
            CAN_MCU.relative,
            lambda m: self.status.append(bytes(m.data)),
            CAN_MCU.qos_profile,
        )
        self.bcu, self.bms = CanTransmitter("BCU"), CanTransmitter("BMS")
        self.bcu_rx = CanReceiver("BCU")  # reads MCU_Status like the BCU would
        self.n = 0
        self.pending = {CAN_BCU.name: b"", CAN_BMS.name: b"", CAN_VCU.name: b""}

    def _can(self, name: str, data: bytes) -> None:
        msg = self.pubs[name].msg_type()
        msg.data = data
        self.pubs[name].publish(msg)

    def cycle(self, torque_request_nm: float | None, motor_speed_rad_s: float = SPEED) -> float:
        """Cycle n: the plant's /io/motor at t_n and the senders' cycle n-1; returns the command."""
        n, t_ns = self.n, self.n * CYCLE_NS
        measured = self.cmds.get(n - 1, 0.0)
        io = joint_state(t_ns, MOTOR_CHANNEL, velocity=[motor_speed_rad_s], effort=[measured])
        self.pubs[IO_MOTOR.name].publish(io)
        if n > 0:
            for name, data in self.pending.items():
                self._can(name, data)
        req = {"AbsActive": 1, "RequestMode": 2, "TorqueRequest": torque_request_nm, "Strategy": 0}
        self.pending = {
            CAN_BCU.name: b""
            if torque_request_nm is None
            else self.bcu.cycle(n, {"BCU_MotorTorqueRequest": req, "BCU_Status": BCU_STATUS}),
            CAN_BMS.name: self.bms.cycle(n, {"BMS_Status": BMS}),
            CAN_VCU.name: b"",
        }
        assert self.spin(self.executor, lambda: n in self.cmds and len(self.status) > n, 10.0), (
            f"MCU did not answer cycle {n}; waiting for {self.node.gate.waiting_for()}"
        )
        self.bcu_rx.receive(self.status[n], t_ns)
        self.n += 1
        return self.cmds[n]


def test_mcu_node_follows_request_within_limits_and_ramps_out(ros_context, executor, spin):
    h = Harness(ros_context, executor, spin, McuNode(context=ros_context))
    cmds = [h.cycle(-2500.0) for _ in range(8)]
    assert cmds[0] == 0.0  # nothing received yet in cycle 0
    regen_limit = min(envelope_nm(SPEED, P), BMS["MaxChargePower"] * 1e3 / (P.efficiency * SPEED))
    assert regen_limit < 2500.0
    assert cmds[1] == -P.torque_rate_nm_per_s * P.cycle_s  # rate limited
    assert cmds[-1] == pytest.approx(-regen_limit)
    status = h.bcu_rx["MCU_Status"]
    assert status.valid
    assert status.values["MotorSpeed"] == round(SPEED * 60 / (2 * math.pi))
    assert status.values["AvailRegenTorque"] == 2 * math.floor(regen_limit / 2)
    assert status.values["FaultFlags"] == 0
    assert status.values["ActualTorque"] == round(cmds[-2])
    # the BCU falls silent: zero torque within the documented deadline, flagged
    last_good = h.n - 1  # its last frame was sent in this cycle and is read in the next
    k = 0
    while h.cycle(None) != 0.0:
        k += 1
        assert k < 50
    assert (h.n - 1 - (last_good + 1)) * CYCLE_S <= zero_torque_deadline_s(P) + 1e-9
    assert int(h.bcu_rx["MCU_Status"].values["FaultFlags"]) & FAULT_REQUEST_TIMEOUT
    assert h.node.diagnostic_values()["invalid_request_cycles"] > 0


def test_mcu_node_rejects_nan_feedback(ros_context, executor, spin):
    h = Harness(ros_context, executor, spin, McuNode(context=ros_context))
    h.cycle(-500.0)
    h.cycle(-500.0)
    before = h.node.counters["rejected_inputs"]
    h.cycle(-500.0, motor_speed_rad_s=math.nan)
    assert h.node.counters["rejected_inputs"] == before + 1
    assert math.isfinite(h.cmds[h.n - 1])


def test_mcu_node_parameters_declared_with_ranges(ros_context, executor):
    node = McuNode(
        context=ros_context, parameter_overrides=[Parameter("max_torque_nm", value=1200.0)]
    )
    executor.add_node(node)
    assert node.app.params.max_torque_nm == 1200.0
    desc = node.describe_parameter("max_power_w")
    assert desc.read_only
    assert desc.floating_point_range[0].to_value == 1e6
    assert "W" in desc.description
    assert matrix().frame("MCU_Status").cycle_time_s == P.cycle_s


def test_mcu_node_refuses_out_of_range_parameter(ros_context):
    with pytest.raises(InvalidParameterValueException):
        McuNode(context=ros_context, parameter_overrides=[Parameter("efficiency", value=1.7)])


def test_mcu_node_realtime_ramps_out_when_requests_stop(ros_context, executor, spin):
    node = McuNode(context=ros_context, parameter_overrides=[Parameter("mode", value="realtime")])
    drv = rclpy.create_node("mcu_rt_harness", context=ros_context)
    executor.add_node(node)
    executor.add_node(drv)
    pubs = {
        t.name: drv.create_publisher(t.msg_class, t.relative, t.qos_profile)
        for t in (IO_MOTOR, CAN_BCU, CAN_BMS)
    }
    cmds: list[float] = []
    drv.create_subscription(
        IO_MOTOR_TORQUE_CMD.msg_class,
        IO_MOTOR_TORQUE_CMD.relative,
        lambda m: cmds.append(m.effort[0]),
        IO_MOTOR_TORQUE_CMD.qos_profile,
    )
    bcu, bms = CanTransmitter("BCU"), CanTransmitter("BMS")
    talking = [True]
    n = [0]
    req = {"AbsActive": 1, "RequestMode": 2, "TorqueRequest": -1500.0, "Strategy": 0}

    def tick() -> None:  # the plant and the BCU, on their own 10 ms timer
        k = n[0]
        pubs[IO_MOTOR.name].publish(
            joint_state(k * CYCLE_NS, MOTOR_CHANNEL, velocity=[SPEED], effort=[0.0])
        )
        for name, data in (
            (CAN_BMS.name, bms.cycle(k, {"BMS_Status": BMS})),
            (
                CAN_BCU.name,
                bcu.cycle(k, {"BCU_MotorTorqueRequest": req, "BCU_Status": BCU_STATUS})
                if talking[0]
                else b"",
            ),
        ):
            msg = pubs[name].msg_type()
            msg.data = data
            pubs[name].publish(msg)
        n[0] += 1

    drv.create_timer(CYCLE_S, tick)
    regen_limit = BMS["MaxChargePower"] * 1e3 / (P.efficiency * SPEED)  # binds here
    assert spin(executor, lambda: bool(cmds) and cmds[-1] == pytest.approx(-regen_limit), 10.0)
    talking[0] = False
    assert spin(executor, lambda: cmds[-1] == 0.0, 2.0)


def test_mcu_node_refuses_a_cycle_other_than_the_graphs(ros_context):
    with pytest.raises(ValueError, match="cycle_s"):
        McuNode(context=ros_context, parameter_overrides=[Parameter("cycle_s", value=0.005)])


def test_mcu_node_installed_without_source_tree_needs_params_file(
    ros_context, monkeypatch, tmp_path
):
    """colcon-installed: no ebus_abs_ws next to the module; --params-file supplies every value."""
    import ebus_mcu.mcu_node as mod
    from ebus_mcu.mcu import ParameterError

    monkeypatch.setattr(mod, "default_params_path", lambda: tmp_path / "absent.yaml")
    values = dataclasses.asdict(P)
    node = McuNode(
        context=ros_context,
        parameter_overrides=[Parameter(k, value=v) for k, v in values.items()],
    )
    assert node.app.params == P
    assert node.describe_parameter("max_torque_nm").floating_point_range[0].to_value == 4000.0
    node.destroy_node()
    with pytest.raises(ParameterError, match="missing parameter"):
        McuNode(
            context=ros_context,
            parameter_overrides=[
                Parameter(k, value=v) for k, v in values.items() if k != "efficiency"
            ],
        )
