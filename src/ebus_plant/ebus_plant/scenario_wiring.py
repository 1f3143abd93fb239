"""The scenario wired to the plant: the PlantSimulator and the BMS transmitter of one run.

Pure (no rclpy). The plant node and the batch engine both build the plant here (`wire_plant`),
from its calibration (PlantParams) and what the scenario sets on it (`PlantScenario`, typed).
The plant node has the latter as ROS parameters (`PLANT_RUN_PARAMS`; road, driver and faults
as JSON strings): `PlantScenario.from_run_params` reads them, `PlantScenario.run_params` is
that flat view of a typed one, and `plant_calibration_of` / `plant_from_parameters` read the
whole flat form (calibration + run) back, as a recording holds it.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from ebus_msgs_py.canbus import CanTransmitter
from ebus_msgs_py.ecu_runtime import frame_faults
from ebus_msgs_py.run_params import NODE_RUN_PARAMS, RunParam, split_run_params
from ebus_plant.params import PlantParams, load_plant_params
from ebus_plant.plant import Sensors
from ebus_plant.simulator import BMS_FRAME, PlantSimulator

#: The plant node's run parameters: how it runs, the scenario and the BMS frame faults.
PLANT_RUN_PARAMS = (
    NODE_RUN_PARAMS[0],  # mode
    RunParam("initial_speed_kmh", 50.0, "initial speed km/h"),
    RunParam("road", '{"surface": "dry_asphalt"}', "road spec (JSON)"),
    RunParam("driver", "{}", "driver spec (JSON)"),
    RunParam("duration_s", 12.0, "hard end of the run, s"),
    RunParam("sensor_faults", "[]", "sensor_stuck faults (JSON)"),
    RunParam("modulator_faults", "[]", "modulator_fault faults (JSON)"),
    RunParam("supply_faults", "[]", "supply_cut faults (JSON)"),
    RunParam("soc_init", 0.6, "initial battery state of charge, 0..1 (assumed)"),
    *NODE_RUN_PARAMS[1:],  # wait_for_graph, expect_recorders
    RunParam("can_faults", "", "JSON list of frame faults on the BMS frames"),
)


_DEFAULT = {p.name: p.default for p in PLANT_RUN_PARAMS}


@dataclass(frozen=True)
class PlantScenario:
    """What a run sets on the plant, typed: the plant node's run parameters but how the node
    runs (``mode``, ``wait_for_graph``, ``expect_recorders``). Road, driver and faults are the
    scenario's specs as plain data (mappings and lists, as JSON has them)."""

    initial_speed_kmh: float
    road: Mapping[str, Any]
    driver: Mapping[str, Any]
    duration_s: float
    sensor_faults: Sequence[Mapping[str, Any]] = ()
    modulator_faults: Sequence[Mapping[str, Any]] = ()
    supply_faults: Sequence[Mapping[str, Any]] = ()
    can_faults: Sequence[Mapping[str, Any]] = ()  # on the BMS frames
    soc_init: float = _DEFAULT["soc_init"]

    @classmethod
    def from_run_params(cls, run: Mapping[str, Any]) -> PlantScenario:
        """From the plant node's run parameters (every one of `PLANT_RUN_PARAMS`, as the node
        declares them or `split_run_params` gives them)."""
        r = run
        return cls(
            initial_speed_kmh=r["initial_speed_kmh"],
            road=json.loads(r["road"]),
            driver=json.loads(r["driver"]),
            duration_s=r["duration_s"],
            sensor_faults=json.loads(r["sensor_faults"]),
            modulator_faults=json.loads(r["modulator_faults"]),
            supply_faults=json.loads(r["supply_faults"]),
            can_faults=json.loads(r["can_faults"]) if r["can_faults"] else [],
            soc_init=float(r["soc_init"]),
        )

    def run_params(self) -> dict[str, Any]:
        """The plant node's run parameters of this scenario (the flat ROS view, JSON strings).
        ``supply_faults`` and ``soc_init`` only when set: recordings of other runs keep their
        parameters."""
        out = {
            "initial_speed_kmh": self.initial_speed_kmh,
            "road": json.dumps(self.road),
            "driver": json.dumps(self.driver),
            "duration_s": self.duration_s,
            "sensor_faults": json.dumps(self.sensor_faults),
            "modulator_faults": json.dumps(self.modulator_faults),
        }
        if self.supply_faults:
            out["supply_faults"] = json.dumps(self.supply_faults)
        if self.soc_init != _DEFAULT["soc_init"]:
            out["soc_init"] = self.soc_init
        out["can_faults"] = json.dumps(self.can_faults)
        return out


@dataclass
class PlantRun:
    """The plant of one run: the simulator and the battery's CAN transmitter (the BMS)."""

    sim: PlantSimulator
    bms_tx: CanTransmitter

    def bms_cycle(self, n: int, sensors: Sensors) -> bytes:
        """The BMS's bus cycle ``n`` from the sensors of that cycle."""
        return self.bms_tx.cycle(n, {BMS_FRAME: self.sim.bms_signals(sensors)})


def wire_plant(params: PlantParams, scenario: PlantScenario) -> PlantRun:
    """The plant of one run from its calibration and what the run sets on it."""
    s = scenario
    spec = {
        "initial_speed_kmh": s.initial_speed_kmh,
        "road": s.road,
        "driver": s.driver,
        "duration_s": s.duration_s,
        "sensor_faults": s.sensor_faults,
        "modulator_faults": s.modulator_faults,
        "supply_faults": s.supply_faults,
    }
    sim = PlantSimulator(params, spec, float(s.soc_init))
    return PlantRun(sim, CanTransmitter("BMS", frame_faults(s.can_faults)))


def plant_calibration_of(values: Mapping[str, Any]) -> PlantParams:
    """The calibration in the plant node's flat parameters (calibration + run, as a
    recording's metadata holds them); ParameterError if it does not load."""
    _, calibration = split_run_params(values, PLANT_RUN_PARAMS)
    return load_plant_params(calibration)


def plant_from_parameters(values: Mapping[str, Any]) -> PlantRun:
    """The plant of one run from the plant node's flat parameters (calibration + run)."""
    run, _ = split_run_params(values, PLANT_RUN_PARAMS)
    return wire_plant(plant_calibration_of(values), PlantScenario.from_run_params(run))
