"""Run parameters: what a node is told about this run, as opposed to its model's calibration.

Pure (no rclpy). A node's parameters are its calibration (a params dataclass, `params.py`) plus
a few run parameters: how it runs (``mode``, the graph start-up) and what the scenario sets on
it (faults, and for the plant the scenario itself). They are defined once, here and in
`ebus_plant.scenario_wiring`: the nodes declare them from these tables
(`ebus_msgs_py.ecu_node.declare_run_params`); what a run sets on an ECU is also typed
(`EcuRun`, which the batch engine takes as it is), and `EcuRun.run_params` is its flat view, the
ROS parameters the node declares.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

MODES = ("lockstep", "realtime")


@dataclass(frozen=True)
class RunParam:
    """One run parameter: name, default (its type is the ROS parameter's type), description."""

    name: str
    default: Any
    description: str
    choices: tuple[str, ...] | None = None


#: Every node of the graph (plant and ECUs).
NODE_RUN_PARAMS = (
    RunParam(
        "mode",
        "lockstep",
        "lockstep (simulated time, cycle-gated) or realtime (wall timer)",
        MODES,
    ),
    RunParam(
        "wait_for_graph",
        False,
        "publish nothing until every subscriber of the topic table (and expect_recorders "
        "recorders) has matched (the graph runner sets it)",
    ),
    RunParam("expect_recorders", 0, "with wait_for_graph: recorders that must have subscribed too"),
)

#: Every ECU (BCU, MCU, VCU): the node's run parameters and the scenario's faults on the ECU.
ECU_RUN_PARAMS = (
    *NODE_RUN_PARAMS,
    RunParam("can_faults", "", "JSON list of frame faults on this ECU's CAN transmit side"),
    RunParam(
        "stop_at_s", -1.0, "node_stop fault: simulated time s at which this ECU dies (-1: never)"
    ),
    RunParam(
        "stop_kill",
        False,
        "node_stop as a real process death: the node SIGKILLs its own process once its lines "
        "dropped (multi-process realtime runs only)",
    ),
)


_ECU_DEFAULT = {p.name: p.default for p in ECU_RUN_PARAMS}


@dataclass(frozen=True)
class EcuRun:
    """What a run sets on an ECU, typed: the scenario's frame faults on its transmit side (as
    mappings of FrameFault's fields) and its node_stop fault."""

    can_faults: Sequence[Mapping[str, Any]] = ()
    stop_at_s: float = _ECU_DEFAULT["stop_at_s"]
    stop_kill: bool = _ECU_DEFAULT["stop_kill"]

    def run_params(self) -> dict[str, Any]:
        """Its flat view: the ECU node's run parameters it sets (``stop_kill`` only when set:
        recordings of other runs keep their parameters)."""
        out: dict[str, Any] = {
            "can_faults": json.dumps(self.can_faults),
            "stop_at_s": self.stop_at_s,
        }
        if self.stop_kill:
            out["stop_kill"] = True
        return out


def check_choice(node: str, p: RunParam, value: Any) -> None:
    """Refuse a value outside ``p.choices``, naming node and parameter."""
    if p.choices is not None and value not in p.choices:
        raise ValueError(f"{node}: parameter {p.name}={value!r}, expected one of {p.choices}")


def split_run_params(
    values: Mapping[str, Any], run_params: Iterable[RunParam]
) -> tuple[dict[str, Any], dict[str, Any]]:
    """A node's flat parameters -> (its run parameters, its calibration), as the node sees them:
    a run parameter not in ``values`` takes its default; the calibration is everything else,
    for the one loader to check."""
    run_params = tuple(run_params)
    names = {p.name for p in run_params}
    run = {p.name: values.get(p.name, p.default) for p in run_params}
    return run, {k: v for k, v in values.items() if k not in names}
