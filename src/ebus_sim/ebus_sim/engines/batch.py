"""The batch engine: the lockstep cycle of the graph, without ROS.

It calls the very same pure pieces the nodes call (PlantSimulator, BcuApp, McuApp, VcuApp,
CanTransmitter / CanReceiver through the DBC), in the order the lockstep protocol fixes
(ebus_msgs_py.lockstep): cycle n: the plant's sensors at t_n and every ECU's CAN cycles 0..n-1
in, every ECU computes, the plant integrates to t_n+1 with the commands. Same inputs, same
bytes on the bus, same numbers as `ebus run` in lockstep (a test compares them), at a fraction
of the cost: for sweeps and parameter studies.
"""

from __future__ import annotations

import json
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ebus_bcu.app import DEENERGISED as BCU_DEAD
from ebus_bcu.app import BcuApp, BcuIoInputs
from ebus_mcu.app import DEENERGISED as MCU_DEAD
from ebus_mcu.app import McuApp, McuIoInputs
from ebus_msgs_py.ecu_runtime import EcuRuntime, frame_faults
from ebus_msgs_py.run_params import EcuRun
from ebus_msgs_py.topics import CYCLE_NS, CYCLE_S
from ebus_plant.scenario_wiring import wire_plant
from ebus_sim.analysis.metrics import compute_metrics
from ebus_sim.analysis.series import BcuStatus, RunSeries, bcu_status_of_cycle, latest_status_at
from ebus_sim.config.parameters import RunParameters, resolve
from ebus_sim.config.scenario import Scenario
from ebus_vcu.app import DEENERGISED as VCU_DEAD
from ebus_vcu.app import VcuApp, VcuIoInputs


@dataclass
class BatchResult:
    series: RunSeries
    metrics: dict[str, Any]
    sim_s: float
    wall_s: float
    cycles: int
    bus_log: list[tuple[int, str, bytes]] = field(default_factory=list)  # (t_ns, sender, cycle)
    diagnostics: dict[str, dict[str, float]] = field(default_factory=dict)  # ECU -> counters
    plant: Any = None  # the PlantSimulator as the run ended (its final state), for follow-on tests

    @property
    def real_time_factor(self) -> float:
        return self.sim_s / self.wall_s if self.wall_s > 0 else float("inf")


def _ecu(dbc_node: str, app: Any, deenergised: Any, run: EcuRun) -> EcuRuntime:
    """One ECU of the batch engine from its application and its run parameters, as the node
    builds it."""
    return EcuRuntime(dbc_node, app, deenergised, frame_faults(run.can_faults), run.stop_at_s)


def run_batch(
    scenario: Scenario,
    strategy: str,
    keep_bus_log: bool = False,
    overrides: Mapping[str, Mapping[str, Any]] | None = None,
    recording: Any = None,
    parameters: RunParameters | None = None,
) -> BatchResult:
    """Run one scenario through the pure steps; returns series and metrics.

    ``recording``: called every cycle with what the graph publishes in it (a
    `ebus_sim.recording.batch_recording.BatchRecording` writes the graph's MCAP); the caller
    closes it. ``parameters``: the run's, when the caller has resolved them already
    (`ebus_sim.config.parameters.resolve` of scenario, strategy and overrides, lockstep).
    """
    params = parameters or resolve(scenario, strategy, overrides)
    plant = wire_plant(params.plant, params.plant_scenario)
    sim = plant.sim
    runs = params.ecu_runs
    ecus = {
        "bcu": _ecu("BCU", BcuApp(params.bcu), BCU_DEAD, runs["bcu"]),
        "mcu": _ecu("MCU", McuApp(params.mcu), MCU_DEAD, runs["mcu"]),
        "vcu": _ecu("VCU", VcuApp(params.vcu), VCU_DEAD, runs["vcu"]),
    }
    rec = _Recorder()
    bus_log: list[tuple[int, str, bytes]] = []
    prev_bus: dict[str, bytes] = {}  # sender -> its CAN cycle n-1
    wall0 = time.perf_counter()
    n = 0
    while True:
        t_ns = n * CYCLE_NS
        sensors, truth = sim.sense(), sim.truth()
        bus: dict[str, bytes] = {"BMS": plant.bms_cycle(n, sensors)}
        io = {
            "bcu": BcuIoInputs.from_sensors(sensors),
            "mcu": McuIoInputs(sensors.motor_speed_rad_s, sensors.motor_torque_nm),
            "vcu": VcuIoInputs(sensors.pedal, sensors.steer_rad),
        }
        out = {}
        for name, ecu in ecus.items():
            for sender in ecu.senders:
                if sender in prev_bus:
                    ecu.receive(prev_bus[sender], t_ns)
            out[name], bus[ecu.dbc_node] = ecu.cycle(n, t_ns, io[name])
        valve_cmd, torque_cmd = out["bcu"].valve_cmd, out["mcu"].torque_cmd_nm
        rec.add(t_ns, truth, bus["BCU"], valve_cmd)
        if recording is not None:
            recording.cycle(n, t_ns, sensors, truth, bus, out, ecus)
        if keep_bus_log:
            bus_log.extend((t_ns, s, b) for s, b in bus.items())
        prev_bus = bus
        if sim.finished():
            break
        sim.advance_cycle(valve_cmd, torque_cmd)
        n += 1
    wall = time.perf_counter() - wall0
    series = rec.series(scenario.name or "", strategy, params)
    metrics = compute_metrics(series)
    diagnostics = {name: ecu.diagnostic_values() for name, ecu in ecus.items()}
    return BatchResult(series, metrics, n * CYCLE_S, wall, n, bus_log, diagnostics, sim)


class _Recorder:
    """Collects per cycle what a recording of the graph holds into a RunSeries: the plant's
    ground truth, and the BCU's view as the graph's recording has it: the BCU_Status frames of
    the BCU's CAN cycle (decoded through the DBC, only in the cycles it is sent), stamped with
    the cycle's time, as the lockstep recorder logs the k-th CAN message at k * CYCLE_NS."""

    def __init__(self) -> None:
        self.rows: dict[str, list] = {}
        self.status_stamps_s: list[float] = []
        self.statuses: list[BcuStatus] = []

    def add(self, t_ns: int, tr: Any, bcu_cycle: bytes, valve_cmd: Any) -> None:
        status = bcu_status_of_cycle(bcu_cycle)
        if status is not None:
            self.status_stamps_s.append(t_ns / 1e9)
            self.statuses.append(status)
        r = self.rows
        for key, value in (
            # the cycle's stamp, as series_from_mcap computes it from a recording (the plant's
            # own clock sums 1 ms steps and drifts from it in the last bits)
            ("t_s", t_ns / 1e9),
            ("vx_mps", tr.vx_mps),
            ("x_m", tr.x_m),
            ("y_m", tr.y_m),
            ("yaw_rate_rad_s", tr.yaw_rate_rad_s),
            ("wheel_speed_rad_s", tr.wheel_speed_rad_s),
            ("slip", tr.slip),
            ("brake_torque_nm", tr.brake_torque_nm),
            ("pneumatic_torque_nm", tr.pneumatic_torque_nm),
            ("motor_brake_torque_nm", tr.motor_brake_torque_nm),
            ("chamber_pressure_pa", tr.chamber_pressure_pa),
            ("motor_torque_nm", tr.motor_torque_nm),
            ("battery_discharge_power_w", tr.battery_discharge_power_w),
            ("battery_net_discharge_energy_j", tr.battery_net_discharge_energy_j),
            ("soc", tr.battery_soc),
            ("pedal", tr.pedal),
            ("steer_rad", tr.steer_rad),
            ("mu_peak", tr.mu_peak),
            ("slip_opt", tr.slip_opt),
            ("applied_brake_torque_nm", tr.applied_brake_torque_nm),
            ("normal_load_n", tr.normal_load_n),
            ("reservoir_pressure_pa", tr.reservoir_pressure_pa),
            ("air_used_nl", tr.air_used_nl),
            ("reservoir_free_air_nl", tr.reservoir_free_air_nl),
            ("valve_cmd", valve_cmd),  # the BCU's /io/valve_cmd of this cycle
        ):
            r.setdefault(key, []).append(value)

    def series(self, scenario: str, strategy: str, params: RunParameters) -> RunSeries:
        """The series of the run, with its parameters: typed (the plant's calibration, for the
        metrics) and flat, as a recording's metadata holds them."""
        parameters = json.loads(params.ros_json())
        a = {k: np.asarray(v, dtype=float) for k, v in self.rows.items()}
        kwargs = {k: v for k, v in a.items() if k in RunSeries.__dataclass_fields__}
        bcu_abs, bcu_lamp = latest_status_at(a["t_s"], self.status_stamps_s, self.statuses)
        return RunSeries(
            **kwargs,
            lambda_star=getattr(params.bcu, "lambda_star", None),
            strategy=strategy,
            scenario=scenario,
            bcu_abs_active=bcu_abs,
            bcu_abs_warning=bcu_lamp,
            parameters=parameters,
            plant_params=params.plant,
        )
