"""VCU node in lockstep with an in-process executor: its CAN output checked by value."""

from __future__ import annotations

import math

import pytest
import rclpy
from rclpy.parameter import Parameter

from ebus_msgs_py.canbus import CanReceiver, CanTransmitter
from ebus_msgs_py.io import joint_state
from ebus_msgs_py.topics import (
    CAN_BCU,
    CAN_BMS,
    CAN_MCU,
    CAN_VCU,
    CYCLE_NS,
    DRIVER_CHANNELS,
    IO_PEDAL,
)
from ebus_vcu.vcu import MODE_BRAKE, default_params_path, load_vcu_params, pedal_to_decel
from ebus_vcu.vcu_node import VcuNode

P = load_vcu_params(default_params_path())


def bms(soc_pct: float, fault: int = 0) -> dict[str, float]:
    return {
        "BmsFault": fault,
        "SOC": soc_pct,
        "PackVoltage": 650.0,
        "PackCurrent": 0.0,
        "MaxChargePower": 200.0,
        "MaxDischargePower": 400.0,
    }


class Harness:
    """Plays the plant (pedal, BMS), the BCU and the MCU around the VCU node, in lockstep."""

    def __init__(self, ctx, executor, spin, node: VcuNode):
        self.executor, self.spin, self.node = executor, spin, node
        self.drv = rclpy.create_node("vcu_test_harness", context=ctx)
        executor.add_node(node)
        executor.add_node(self.drv)
        self.pubs = {
            t.name: self.drv.create_publisher(t.msg_class, t.relative, t.qos_profile)
            for t in (IO_PEDAL, CAN_BCU, CAN_BMS, CAN_MCU)
        }
        self.out: list[bytes] = []
        self.drv.create_subscription(
            CAN_VCU.msg_class,
            CAN_VCU.relative,
            lambda m: self.out.append(bytes(m.data)),
            CAN_VCU.qos_profile,
        )
        self.bms = CanTransmitter("BMS")
        self.bcu_rx = CanReceiver("BCU")  # reads the VCU frames like the BCU would
        self.n = 0
        self.pending = b""

    def cycle(self, pedal: float, soc_pct: float = 60.0, fault: int = 0) -> None:
        n, t_ns = self.n, self.n * CYCLE_NS
        msg = joint_state(t_ns, DRIVER_CHANNELS, position=[pedal, 0.0])
        self.pubs[IO_PEDAL.name].publish(msg)
        if n > 0:
            for name, data in (
                (CAN_BMS.name, self.pending),
                (CAN_BCU.name, b""),
                (CAN_MCU.name, b""),
            ):
                msg = self.pubs[name].msg_type()
                msg.data = data
                self.pubs[name].publish(msg)
        self.pending = self.bms.cycle(n, {"BMS_Status": bms(soc_pct, fault)})
        assert self.spin(self.executor, lambda: len(self.out) > n, 10.0), (
            f"VCU did not answer cycle {n}; waiting for {self.node.gate.waiting_for()}"
        )
        self.bcu_rx.receive(self.out[n], t_ns)
        self.n += 1


def test_vcu_node_brake_demand_and_allowance(ros_context, executor, spin):
    h = Harness(ros_context, executor, spin, VcuNode(context=ros_context))
    for _ in range(6):
        h.cycle(0.5, soc_pct=94.0)
    demand = h.bcu_rx["VCU_BrakeDemand"]
    assert demand.valid
    assert demand.values["PedalTravel"] == pytest.approx(50.0)
    assert demand.values["DemandDecel"] == pytest.approx(pedal_to_decel(0.5, P), abs=0.005)
    assert demand.values["VehicleMode"] == MODE_BRAKE
    regen = h.bcu_rx["VCU_RegenAllowance"]
    assert regen.valid
    f = (P.soc_full_pct - 94.0) / (P.soc_full_pct - P.soc_derate_start_pct)
    assert regen.values["RegenTorqueAllowance"] == math.floor(P.regen_torque_max_nm * f + 1e-9)
    assert regen.values["RegenPowerAllowance"] == math.floor(200.0 * f + 1e-9)
    assert regen.values["RegenEnable"] == 1
    # a full battery: no regen
    for _ in range(4):
        h.cycle(0.5, soc_pct=100.0)
    assert h.bcu_rx["VCU_RegenAllowance"].values["RegenTorqueAllowance"] == 0
    assert h.bcu_rx["VCU_RegenAllowance"].values["RegenEnable"] == 0


def test_vcu_node_rejects_nan_pedal(ros_context, executor, spin):
    h = Harness(ros_context, executor, spin, VcuNode(context=ros_context))
    h.cycle(1.0)
    h.cycle(1.0)
    h.cycle(math.nan)
    assert h.node.counters["rejected_inputs"] == 1
    h.cycle(1.0)
    assert h.bcu_rx["VCU_BrakeDemand"].values["DemandDecel"] == P.max_decel_mps2


def test_vcu_node_parameters(ros_context, executor):
    node = VcuNode(
        context=ros_context, parameter_overrides=[Parameter("max_decel_mps2", value=6.0)]
    )
    executor.add_node(node)
    assert node.app.params.max_decel_mps2 == 6.0
    desc = node.describe_parameter("soc_full_pct")
    assert desc.read_only
    assert desc.floating_point_range[0].to_value == 100.0


def test_vcu_node_installed_without_source_tree_needs_params_file(
    ros_context, monkeypatch, tmp_path
):
    import dataclasses

    import ebus_vcu.vcu_node as mod
    from ebus_vcu.vcu import ParameterError

    monkeypatch.setattr(mod, "default_params_path", lambda: tmp_path / "absent.yaml")
    values = dataclasses.asdict(P)
    node = VcuNode(
        context=ros_context,
        parameter_overrides=[Parameter(k, value=v) for k, v in values.items()],
    )
    assert node.app.params == P
    node.destroy_node()
    with pytest.raises(ParameterError, match="soc_full_pct"):
        VcuNode(
            context=ros_context,
            parameter_overrides=[
                Parameter(k, value=v) for k, v in values.items() if k != "soc_full_pct"
            ],
        )
