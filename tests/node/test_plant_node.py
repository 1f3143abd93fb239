"""The plant node in an in-process executor: commands in, sensors and ground truth out.

A test node plays the three ECUs: it answers every cycle with valve and torque commands and an
(empty) CAN cycle per ECU, as the lockstep protocol asks, and checks what the plant publishes.
"""

from __future__ import annotations

import pytest

from ebus_msgs_py.io import joint_state, stamp_to_ns
from ebus_msgs_py.topics import (
    CAN_BCU,
    CAN_MCU,
    CAN_VCU,
    CYCLE_NS,
    IO_BRAKE_PRESSURE,
    IO_MOTOR,
    IO_MOTOR_TORQUE_CMD,
    IO_VALVE_CMD,
    IO_WHEEL_SPEED,
    MOTOR_CHANNEL,
    PLANT_ODOM,
    PLANT_WHEELS,
    TOPIC_TABLE,
    WHEELS,
    published_by,
)
from helpers.params import plant_overrides


class FakeEcus:
    """Plays BCU, MCU and VCU on the wire (the real ECU nodes have their own tests)."""

    def __init__(self, node, valve_cmd, torque_nm):
        self.node = node
        self.valve_cmd, self.torque_nm = valve_cmd, torque_nm
        self.pubs = {
            t.name: node.create_publisher(t.msg_class, t.relative, t.qos_profile)
            for t in (IO_VALVE_CMD, IO_MOTOR_TORQUE_CMD, CAN_BCU, CAN_MCU, CAN_VCU)
        }
        self.got: dict[str, list] = {t.name: [] for t in published_by("plant")}
        for t in published_by("plant"):
            node.create_subscription(
                t.msg_class, t.relative, lambda m, n=t.name: self.on_msg(n, m), t.qos_profile
            )

    def on_msg(self, name, msg):
        self.got[name].append(msg)
        if name == IO_WHEEL_SPEED.name:  # one answer per plant cycle
            t_ns = stamp_to_ns(msg.header.stamp)
            self.pubs[IO_VALVE_CMD.name].publish(joint_state(t_ns, WHEELS, position=self.valve_cmd))
            self.pubs[IO_MOTOR_TORQUE_CMD.name].publish(
                joint_state(t_ns, MOTOR_CHANNEL, effort=[self.torque_nm])
            )
            for t in (CAN_BCU, CAN_MCU, CAN_VCU):
                self.pubs[t.name].publish(t.msg_class())


@pytest.mark.parametrize(("valve", "expect_pressure"), [(1, "rises"), (-1, "stays_zero")])
def test_plant_node_steps_in_lockstep_and_obeys_the_valves(
    ros_context, executor, spin, valve, expect_pressure
):
    from rclpy.node import Node

    from ebus_plant.plant_node import PlantNode

    ecus = FakeEcus(Node("fake_ecus", context=ros_context), (valve,) * 4, -300.0)
    executor.add_node(ecus.node)
    plant = PlantNode(context=ros_context, parameter_overrides=plant_overrides())
    executor.add_node(plant)
    assert spin(executor, lambda: plant.done, 20.0), plant.waiting_for()
    n = plant.cycle + 1  # cycles 0..plant.cycle were published
    for t in published_by("plant"):
        if t.rate_hz == 100:
            assert len(ecus.got[t.name]) == n, t.name  # every cycle, every topic: 100 Hz
    stamps = [stamp_to_ns(m.header.stamp) for m in ecus.got[PLANT_ODOM.name]]
    assert stamps == [k * CYCLE_NS for k in range(n)]
    assert n == 51  # duration 0.5 s at 10 ms, cycle 0 included
    pressures = [m.effort[0] for m in ecus.got[IO_BRAKE_PRESSURE.name]]
    if expect_pressure == "rises":
        assert pressures[-1] > 5e5  # the foot-valve pressure passed through
    else:
        assert max(pressures) < 1e3  # exhaust held the chamber at atmosphere
    motor = ecus.got[IO_MOTOR.name][10]  # 0.1 s: lag settled, wheels not yet locked
    assert motor.effort[0] == pytest.approx(-300.0, rel=0.05)
    wheels = ecus.got[PLANT_WHEELS.name][-1]
    assert list(wheels.name) == list(WHEELS)
    odom = ecus.got[PLANT_ODOM.name]
    assert odom[-1].twist.twist.linear.x < odom[0].twist.twist.linear.x  # braking


def test_plant_node_refuses_a_bad_parameter_by_name(ros_context):
    from ebus_plant.params import ParameterError
    from ebus_plant.plant_node import PlantNode

    overrides = [p for p in plant_overrides() if p.name != "vehicle.mass_kg"]
    with pytest.raises(ParameterError, match=r"vehicle\.mass_kg"):
        PlantNode(context=ros_context, parameter_overrides=overrides)


def test_plant_node_describes_each_scenario_parameter_as_itself(ros_context):
    """Every scenario/run parameter has its own descriptor: name, type and description of its
    own (one shared descriptor object made all of them describe themselves as the last one)."""
    from rcl_interfaces.msg import ParameterType

    from ebus_plant.plant_node import PlantNode

    plant = PlantNode(context=ros_context, parameter_overrides=plant_overrides())
    expected = {
        "mode": ParameterType.PARAMETER_STRING,
        "initial_speed_kmh": ParameterType.PARAMETER_DOUBLE,
        "road": ParameterType.PARAMETER_STRING,
        "driver": ParameterType.PARAMETER_STRING,
        "duration_s": ParameterType.PARAMETER_DOUBLE,
        "sensor_faults": ParameterType.PARAMETER_STRING,
        "soc_init": ParameterType.PARAMETER_DOUBLE,
        "wait_for_graph": ParameterType.PARAMETER_BOOL,
        "expect_recorders": ParameterType.PARAMETER_INTEGER,
        "can_faults": ParameterType.PARAMETER_STRING,
    }
    try:
        descriptions = set()
        for name, kind in expected.items():
            desc = plant.describe_parameter(name)
            assert (desc.name, desc.type) == (name, kind)
            assert desc.read_only, name
            descriptions.add(desc.description)
        assert len(descriptions) == len(expected)
        mass = plant.describe_parameter("vehicle.mass_kg")
        assert (mass.name, mass.type) == ("vehicle.mass_kg", ParameterType.PARAMETER_DOUBLE)
    finally:
        plant.destroy_node()


def test_ground_truth_topics_are_published_only_by_the_plant():
    for t in TOPIC_TABLE:
        if t.kind == "plant":
            assert t.publisher == "plant"


class LateEcus:
    """Plays BCU and MCU in realtime: answers each wheel-speed sample ``delay_s`` of wall time
    later (an overloaded ECU), up to the sample of cycle ``last`` (then it is dead)."""

    def __init__(self, node, delay_s, last):
        import collections
        import time

        self.node, self.delay_s, self.last, self.clock = node, delay_s, last, time.monotonic
        self.pending = collections.deque()
        self.pubs = {
            t.name: node.create_publisher(t.msg_class, t.relative, t.qos_profile)
            for t in (IO_VALVE_CMD, IO_MOTOR_TORQUE_CMD)
        }
        node.create_subscription(
            IO_WHEEL_SPEED.msg_class,
            IO_WHEEL_SPEED.relative,
            self.on_sample,
            IO_WHEEL_SPEED.qos_profile,
        )
        node.create_timer(0.001, self.answer_due)

    def on_sample(self, msg):
        t_ns = stamp_to_ns(msg.header.stamp)
        if t_ns <= self.last * CYCLE_NS:
            self.pending.append((self.clock() + self.delay_s, t_ns))

    def answer_due(self):
        while self.pending and self.pending[0][0] <= self.clock():
            _, t_ns = self.pending.popleft()
            self.pubs[IO_VALVE_CMD.name].publish(joint_state(t_ns, WHEELS, position=(1,) * 4))
            self.pubs[IO_MOTOR_TORQUE_CMD.name].publish(
                joint_state(t_ns, MOTOR_CHANNEL, effort=[-300.0])
            )


# wall-clock timing is its subject (a 25 ms late answer inside the hold): run alone, after the
# parallel part (scripts/test.sh); on a machine at load 8 the answer came after the hold once
@pytest.mark.serial
@pytest.mark.parametrize(
    ("last", "waits", "misses"),
    [
        (10**6, "every step", 0),  # late but alive: every step held, none taken without it
        (10, "until it died", 1),  # dies after cycle 10: one step taken without it, then no wait
        (-1, "none", 0),  # never answered: never waited for
    ],
)
def test_realtime_plant_holds_its_step_for_late_answers(
    ros_context, executor, spin, last, waits, misses
):
    """A realtime step is held (up to ANSWER_HOLD_S) for the answers to the sample last
    published, taken as soon as they arrive, and counted; an ECU that stops answering costs
    one held step, then is not waited for."""
    from rclpy.node import Node

    from ebus_plant.plant_node import ANSWER_HOLD_S, PlantNode

    delay_s = 0.025  # later than a slot, shorter than the hold
    assert 0.01 < delay_s < ANSWER_HOLD_S
    ecus = LateEcus(Node("late_ecus", context=ros_context), delay_s, last)
    executor.add_node(ecus.node)
    plant = PlantNode(
        context=ros_context, parameter_overrides=plant_overrides(mode="realtime", duration_s=0.3)
    )
    executor.add_node(plant)
    assert spin(executor, lambda: plant.done, 30.0)
    steps = plant.cycle
    assert steps == 30
    for ecu in ("bcu", "mcu"):
        held, missed = plant.timing[f"answer_waits.{ecu}"], plant.timing[f"answer_misses.{ecu}"]
        assert missed == misses, ecu
        if waits == "every step":
            assert held >= steps - 2, (ecu, held)  # the first sample or two may beat the slot
        elif waits == "until it died":
            assert 5 <= held <= last + 1, (ecu, held)
        else:
            assert held == 0, ecu
