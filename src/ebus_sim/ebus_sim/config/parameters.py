"""The parameters of every node for one run: the parameter files, the scenario and overrides.

Parameter files are ROS 2 ``--params-file`` YAML in ebus_abs_ws/params/ (``plant_<load>.yaml``,
``bcu.yaml``, ``mcu.yaml``, ``vcu.yaml``). `resolve` is the one place they are read, overridden
and joined with what the scenario sets: it gives every node's parameters typed
(`RunParameters`: PlantParams, BcuParams, McuParams, VcuParams, the plant's `PlantScenario` and
each ECU's `EcuRun`), which the batch engine takes as they are. The graph's nodes take ROS
parameters (flat name -> value): `RunParameters.ros` is that view (`node_parameters`, recorded
in a recording's metadata too). Overrides (``{node: {parameter: value}}``) come from
``--param NODE.NAME=VALUE`` (`parse_overrides`, one value each) or `ebus sweep` (`parse_param`,
a list of values).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml

from ebus_msgs_py import params as node_params
from ebus_msgs_py.params import apply_overrides, read_params_file, to_ros
from ebus_sim.config.scenario import Scenario, workspace_dir

if TYPE_CHECKING:
    from ebus_bcu.params import BcuParams
    from ebus_mcu.params import McuParams
    from ebus_msgs_py.run_params import EcuRun
    from ebus_plant.params import PlantParams
    from ebus_plant.scenario_wiring import PlantScenario
    from ebus_vcu.params import VcuParams

NODES = ("plant", "bcu", "mcu", "vcu")
ECUS = ("bcu", "mcu", "vcu")

#: Node parameters every run sets itself (`node_parameters`), so that an override of one would
#: be replaced unseen: NODE.NAME -> what sets it instead, as (the option of `ebus run` and
#: `ebus launch`, the key of a sweep spec). `parse_overrides` and the sweep spec refuse them.
RUN_SET = {
    "bcu.strategy": ("--strategy", "strategies:"),
    **{f"{node}.mode": ("--mode", "engine:") for node in NODES},
}


def params_dir() -> Path:
    return workspace_dir() / "params"


def param_files(scenario: Scenario) -> dict[str, Path]:
    d = params_dir()
    return {
        "plant": d / f"plant_{scenario.vehicle.load}.yaml",
        "bcu": d / "bcu.yaml",
        "mcu": d / "mcu.yaml",
        "vcu": d / "vcu.yaml",
    }


@dataclass(frozen=True)
class RunParameters:
    """Every node's parameters for one run, resolved once and typed (`resolve`)."""

    mode: str  # every node's: lockstep | realtime
    plant: PlantParams
    bcu: BcuParams
    mcu: McuParams
    vcu: VcuParams
    plant_scenario: PlantScenario  # what the scenario sets on the plant
    ecu_runs: Mapping[str, EcuRun]  # "bcu" | "mcu" | "vcu" -> what the scenario sets on it

    def ros(self) -> dict[str, dict[str, Any]]:
        """The flat view: every node's ROS parameters ({node: {name: value}}), as the graph's
        nodes take them and a recording's metadata holds them."""
        out = {node: to_ros(getattr(self, node)) | {"mode": self.mode} for node in NODES}
        out["plant"] |= self.plant_scenario.run_params()
        for node in ECUS:
            out[node] |= self.ecu_runs[node].run_params()
        # The ECUs do not set use_sim_time: in lockstep their cycle time comes from the gate
        # (the stamps of their inputs), and a /clock subscription per ECU would cost three extra
        # rclpy callbacks per cycle for nothing but log time stamps.
        return out

    def ros_json(self) -> str:
        """The flat view as a recording's metadata holds it (JSON, keys sorted)."""
        return json.dumps(self.ros(), sort_keys=True, default=str)


def resolve(
    scenario: Scenario,
    strategy: str,
    overrides: Mapping[str, Mapping[str, Any]] | None = None,
    mode: str = "lockstep",
) -> RunParameters:
    """Every node's parameters for one run: the parameter files, ``overrides`` and the
    scenario, each node's calibration loaded (checked) by the one loader.

    ``overrides`` ({node: {parameter: value}}, e.g. from `ebus sweep`) replace file values; an
    override of a parameter the file does not have is refused, naming it.
    """
    from ebus_msgs_py.run_params import EcuRun
    from ebus_plant.scenario_wiring import PlantScenario

    files = param_files(scenario)
    values = {node: read_params_file(files[node], node) for node in NODES}
    for node, given in (overrides or {}).items():
        if node not in values:
            raise ValueError(f"override for unknown node {node!r} (nodes: {', '.join(NODES)})")
        values[node] = apply_overrides(values[node], given, node, files[node].name)
    values["bcu"]["strategy"] = strategy
    classes = _node_classes()
    calibration = {node: node_params.load(classes[node], values[node]) for node in NODES}
    plant_scenario = PlantScenario(
        initial_speed_kmh=float(scenario.initial_speed_kmh),
        road=scenario.road.spec(),
        driver=scenario.driver.model_dump(),
        duration_s=float(scenario.duration_s),
        sensor_faults=scenario.stuck_sensors(),
        modulator_faults=scenario.modulator_faults(),
        supply_faults=scenario.supply_faults(),
        can_faults=scenario.frame_faults_of("BMS"),
    )
    ecu_runs = {
        node: EcuRun(
            can_faults=scenario.frame_faults_of(node.upper()),
            stop_at_s=float(scenario.stop_at_s(node)),
            stop_kill=scenario.kills(node),
        )
        for node in ECUS
    }
    return RunParameters(mode, **calibration, plant_scenario=plant_scenario, ecu_runs=ecu_runs)


def node_parameters(
    scenario: Scenario,
    strategy: str,
    mode: str,
    overrides: Mapping[str, Mapping[str, Any]] | None = None,
) -> dict[str, dict[str, Any]]:
    """Every parameter of every node for one run, flat (ROS names): `resolve`'s `ros` view."""
    return resolve(scenario, strategy, overrides, mode).ros()


def check_overrides(scenario: Scenario, overrides: Mapping[str, Mapping[str, Any]]) -> None:
    """Every override names a node and a parameter of it and is of its type and within its range,
    as the node's own loader checks it (ValueError naming node and parameter). Checked before a
    run starts: a graph node would find a wrong type only while starting, in rclpy's words."""
    files = param_files(scenario)
    classes = _node_classes()
    for node, values in overrides.items():
        if node not in classes:
            raise ValueError(f"override for unknown node {node!r} (nodes: {', '.join(NODES)})")
        merged = apply_overrides(
            read_params_file(files[node], node), values, node, files[node].name
        )
        node_params.load(classes[node], merged)


@cache
def _node_classes() -> dict[str, type]:
    from ebus_bcu.params import BcuParams
    from ebus_mcu.params import McuParams
    from ebus_plant.params import PlantParams
    from ebus_vcu.params import VcuParams

    return {"plant": PlantParams, "bcu": BcuParams, "mcu": McuParams, "vcu": VcuParams}


def to_overrides(values: Mapping[str, Any]) -> list:
    from rclpy.parameter import Parameter

    return [Parameter(k, value=v) for k, v in values.items()]


def write_params_file(path: Path, node: str, values: Mapping[str, Any]) -> None:
    path.write_text(yaml.safe_dump({node: {"ros__parameters": dict(values)}}, sort_keys=True))


def run_parameters_json(scenario: Scenario, strategy: str, mode: str, overrides=None) -> str:
    """Every node's flat parameters as a recording's metadata holds them (`RunParameters.ros_json`)."""
    return resolve(scenario, strategy, overrides, mode).ros_json()


def parse_param(text: str) -> tuple[str, str, list[Any]]:
    """``node.name=v1,v2,...`` -> (node, name, [values]) with YAML-typed values."""
    if "=" not in text or "." not in text.split("=", 1)[0]:
        raise ValueError(f"--param {text!r}: expected NODE.NAME=V1,V2,... (e.g. bcu.k_1_s=20,40)")
    key, values = text.split("=", 1)
    node, name = key.split(".", 1)
    vals = [yaml.safe_load(v) for v in values.split(",") if v != ""]
    if not vals:
        raise ValueError(f"--param {text!r}: no values")
    for v in vals:
        if _non_finite(v):
            raise ValueError(f"--param {text!r}: {node}.{name} = {v}: not a finite number")
    return node, name, vals


#: What a user may type for a non-finite number (YAML's own spellings and Python's)
_NON_FINITE_WORDS = {"nan", ".nan", "inf", "+inf", "-inf", ".inf", "+.inf", "-.inf"}
_NON_FINITE_WORDS |= {"infinity", "+infinity", "-infinity"}


def _non_finite(v: Any) -> bool:
    if isinstance(v, float):
        return not math.isfinite(v)
    return isinstance(v, str) and v.strip().lower() in _NON_FINITE_WORDS


def parse_overrides(texts: list[str] | None) -> dict[str, dict[str, Any]]:
    """``--param NODE.NAME=VALUE`` (repeatable) -> {node: {name: value}}; one value each."""
    out: dict[str, dict[str, Any]] = {}
    for text in texts or []:
        node, name, values = parse_param(text)
        if f"{node}.{name}" in RUN_SET:
            use = RUN_SET[f"{node}.{name}"][0]
            raise ValueError(
                f"--param {text!r}: {node}.{name} is set by the run itself (use {use})"
            )
        if len(values) != 1:
            raise ValueError(f"--param {text!r}: one value per run (a grid is `ebus sweep`)")
        out.setdefault(node, {})[name] = values[0]
    return out
