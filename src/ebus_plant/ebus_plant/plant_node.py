"""The plant node: the HIL real-time simulator. Steps the pure models, drives the I/O lines.

Lockstep (default): publishes cycle n (clock, sensors, ground truth, the BMS's CAN cycle), then
waits for the ECUs' commands for cycle n (ebus_msgs_py.lockstep) before integrating to t_n+1.
Realtime: a wall-clock timer integrates one cycle with the latest commands, when the rig's
scheduler (rig.RigScheduler: held steps, missed answers and slots) says so.
The run ends at standstill (after braking) or at duration_s; ``done`` is then set.

A command that cannot be used (NaN, infinite, a channel missing) is refused: the plant keeps the
last good command, counts it and announces it on /diagnostics (level WARN, naming the topic and
the value) in the cycle after; a run without bad input publishes no /diagnostics from the plant.
"""

from __future__ import annotations

import sys
import time

from rclpy.node import Node
from rclpy.task import Future

from ebus_msgs_py.ecu_node import cycle_of_stamp, declare_run_params, run_node
from ebus_msgs_py.ecu_runtime import DIAG_EVERY_CYCLES
from ebus_msgs_py.io import InputError, can_cycle_message, read_joint
from ebus_msgs_py.lockstep import CycleGate
from ebus_msgs_py.ros_params import declare_params
from ebus_msgs_py.topics import (
    CAN_BMS,
    CLOCK,
    CYCLE_NS,
    CYCLE_S,
    DIAGNOSTICS,
    IO_BRAKE_PRESSURE,
    IO_IMU,
    IO_MOTOR,
    IO_MOTOR_TORQUE_CMD,
    IO_PEDAL,
    IO_VALVE_CMD,
    IO_WHEEL_SPEED,
    MOTOR_CHANNEL,
    PLANT_BRAKES,
    PLANT_ODOM,
    PLANT_POWERTRAIN,
    PLANT_TYRES,
    PLANT_WHEELS,
    VALVE_INFLATE,
    WHEELS,
)
from ebus_plant.params import PlantParams
from ebus_plant.rig import RigScheduler
from ebus_plant.ros_messages import io_messages, truth_messages
from ebus_plant.scenario_wiring import PLANT_RUN_PARAMS, PlantScenario, wire_plant

PUBLISHED = (
    CLOCK,
    IO_WHEEL_SPEED,
    IO_BRAKE_PRESSURE,
    IO_IMU,
    IO_PEDAL,
    IO_MOTOR,
    PLANT_ODOM,
    PLANT_WHEELS,
    PLANT_TYRES,
    PLANT_BRAKES,
    PLANT_POWERTRAIN,
    CAN_BMS,
)
COMMANDS = (IO_VALVE_CMD, IO_MOTOR_TORQUE_CMD)
#: Realtime: the ECU answering each command line (its topic's publisher in the topic table).
ANSWERING_ECU = {t.name: t.publisher for t in COMMANDS}
#: Realtime: the longest a step is held for the ECUs' answers to the last sample [s] (assumed:
#: five cycles, longer than the timer slips measured on a loaded 2-core host, ~30 ms).
ANSWER_HOLD_S = 0.05
START_TIMEOUT_S = 30.0  # wall time to wait for the graph's subscribers before starting anyway


def declare_plant_parameters(node: Node) -> PlantParams:
    """Declare every plant model parameter (no defaults: the --params-file supplies them).

    A missing or out-of-range value is refused by the one loader, naming the parameter.
    """
    return declare_params(node, PlantParams)


class PlantNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__("plant", **kwargs)
        run = declare_run_params(self, PLANT_RUN_PARAMS)
        self.mode = run["mode"]
        self.wait_for_graph = run["wait_for_graph"]
        self.expect_recorders = run["expect_recorders"]
        self.plant = wire_plant(declare_plant_parameters(self), PlantScenario.from_run_params(run))
        self.sim = self.plant.sim
        self.pubs = {
            t.name: self.create_publisher(t.msg_class, t.relative, t.qos_profile) for t in PUBLISHED
        }
        self.valve_cmd = (VALVE_INFLATE,) * 4
        self.torque_cmd_nm = 0.0
        self.rejected_inputs = 0
        self.last_rejected = ""
        self._announced_rejected = 0
        self.diag_pub = self.create_publisher(
            DIAGNOSTICS.msg_class, DIAGNOSTICS.relative, DIAGNOSTICS.qos_profile
        )
        self.done = False
        self.finished = Future()  # completes when the run is over (for spin_until_future_complete)
        self.cycle = 0
        self.wall_start = time.monotonic()
        self.rig = RigScheduler(ANSWERING_ECU, round(ANSWER_HOLD_S / CYCLE_S), CYCLE_S)
        self.timing = self.rig.timing  # the counters announced on /diagnostics
        for t in COMMANDS:
            self.create_subscription(
                t.msg_class, t.relative, lambda m, n=t.name: self._on_cmd(n, m), t.qos_profile
            )
        if self.mode == "lockstep":
            # The plant waits for the two ECUs that drive its I/O lines; the VCU (CAN only) is
            # held in step by its consumers, which wait for its CAN cycles (lockstep.py).
            self.gate = CycleGate([t.name for t in COMMANDS], [], can_lag=0)
        # With wait_for_graph (the runner's graphs), start once every subscriber the table names
        # (plus the recorders the runner announces) has matched: a run can be shorter than discovery across processes, and a recorder
        # that matched after the plant exited would have nothing (transient-local history only
        # helps while the publisher lives).
        self._expected = {
            t.name: len(t.subscribers) + self.expect_recorders
            for t in PUBLISHED
            if t is not CLOCK and self.wait_for_graph
        }
        self._start_wall = time.monotonic()
        self._timer = None
        self._start_timer = self.create_timer(0.01, self._try_start)

    def _try_start(self) -> None:
        missing = {
            n: (self.pubs[n].get_subscription_count(), k)
            for n, k in self._expected.items()
            if self.pubs[n].get_subscription_count() < k
        }
        waited = time.monotonic() - self._start_wall
        if missing and waited < START_TIMEOUT_S:
            return
        if missing:
            self.get_logger().warning(
                f"starting after {waited:.0f} s without every subscriber "
                f"(have, expected): {missing}"
            )
        self._start_timer.cancel()
        self.wall_start = time.monotonic()
        self._publish_cycle()  # cycle 0
        if self.mode == "realtime":
            self._timer = self.create_timer(CYCLE_S, self._on_timer)

    def _apply(self, name: str, msg) -> bool:
        """Take one command; False (counted, logged) when it cannot be used."""
        try:
            if name == IO_VALVE_CMD.name:
                vals = read_joint(msg, WHEELS, "position", name)
                self.valve_cmd = tuple(max(-1, min(1, round(v))) for v in vals)
            else:
                self.torque_cmd_nm = read_joint(msg, MOTOR_CHANNEL, "effort", name)[0]
        except InputError as exc:
            self.rejected_inputs += 1
            self.last_rejected = str(exc)
            self.get_logger().warning(f"rejected {name}: {exc}", throttle_duration_sec=1.0)
            return False
        return True

    def _on_cmd(self, name: str, msg) -> None:
        if self.mode == "lockstep":
            self.gate.put_io(name, cycle_of_stamp(msg.header.stamp), msg)
            self._drain()
        elif self._apply(name, msg):
            if self.rig.answer(name, cycle_of_stamp(msg.header.stamp), self.cycle):
                self._realtime_step()

    def _drain(self) -> None:
        while not self.done and self.gate.ready():
            _, io, _ = self.gate.take()
            for name, msg in io.items():
                self._apply(name, msg)
            self._advance()

    def _on_timer(self) -> None:
        """A realtime slot, every CYCLE_S of wall time, as on a HIL rig (rig.RigScheduler)."""
        if not self.done and self.rig.slot(self.cycle):
            self._realtime_step()
        if self.done and self._timer is not None:
            self._timer.cancel()

    def _realtime_step(self) -> None:
        self._advance()
        first = getattr(self, "wall_first", None)  # unset when the run ended at cycle 0
        self.rig.stepped(self.cycle, 0.0 if first is None else time.monotonic() - first)
        if self.done or self.cycle % DIAG_EVERY_CYCLES == 0:
            self.diag_pub.publish(self._diagnostics(self.cycle * CYCLE_NS))

    def _advance(self) -> None:
        """Every ECU has answered the cycle last published: end the run or integrate on."""
        if self.sim.finished():
            self.done = True
            self.wall_done = time.monotonic()
            self.finished.set_result(self.cycle)
            return
        if self.cycle == 0:  # every ECU is up: the run proper starts
            self.wall_first = time.monotonic()
        self.sim.advance_cycle(self.valve_cmd, self.torque_cmd_nm)
        self.cycle += 1
        self._publish_cycle()

    def run_timing(self) -> dict[str, float]:
        """Simulated and wall time of the run proper (from the first cycle every ECU answered)."""
        wall = getattr(self, "wall_done", time.monotonic()) - getattr(self, "wall_first", 0.0)
        return {"cycles": self.cycle, "sim_s": self.cycle * CYCLE_S, "wall_s": wall}

    def waiting_for(self) -> list[str]:
        return self.gate.waiting_for() if self.mode == "lockstep" else []

    def flush(self, timeout_s: float = 5.0) -> bool:
        """Wait until every subscriber acknowledged everything published (before exit)."""
        from rclpy.duration import Duration

        pubs = [*self.pubs.values(), self.diag_pub]
        return all(p.wait_for_all_acked(Duration(seconds=timeout_s)) for p in pubs)

    def _publish_cycle(self) -> None:
        n = self.cycle
        t_ns = n * CYCLE_NS
        sensors, truth = self.sim.sense(), self.sim.truth()
        for topic, msg in io_messages(t_ns, sensors):
            self.pubs[topic.name].publish(msg)
        for topic, msg in truth_messages(t_ns, truth):
            self.pubs[topic.name].publish(msg)
        self.pubs[CAN_BMS.name].publish(can_cycle_message(self.plant.bms_cycle(n, sensors)))
        if self.rejected_inputs != self._announced_rejected:
            self._announced_rejected = self.rejected_inputs
            self.diag_pub.publish(self._diagnostics(t_ns))

    def _diagnostics(self, t_ns: int):
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

        from ebus_msgs_py.io import ns_to_stamp

        arr = DiagnosticArray()
        arr.header.stamp = ns_to_stamp(t_ns)
        st = DiagnosticStatus(name=self.get_name(), hardware_id="plant")
        values = {"rejected_inputs": self.rejected_inputs, "cycles": self.cycle}
        st.level = DiagnosticStatus.WARN if self.rejected_inputs else DiagnosticStatus.OK
        notes = [f"rejected {self.rejected_inputs} inputs (last: {self.last_rejected})"]
        if self.mode == "realtime":
            values |= self.timing
            if self.rig.missed_anything():
                st.level = DiagnosticStatus.WARN
            notes.append(self.rig.note(self.cycle))
        st.message = "; ".join(notes) if self.rejected_inputs else notes[-1]
        st.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        arr.status = [st]
        return arr


def main(argv: list[str] | None = None) -> int:
    return run_node(PlantNode, argv, done=lambda node: node.done)


if __name__ == "__main__":
    sys.exit(main())
