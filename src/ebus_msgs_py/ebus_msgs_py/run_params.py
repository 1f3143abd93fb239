"""Run parameters: what a node is told about this run, as opposed to its model's calibration.

Pure (no rclpy). A node's parameters are its calibration (a params dataclass, `params.py`) plus
a few run parameters: how it runs (``mode``, the graph start-up) and what the scenario sets on
it (faults, and for the plant the scenario itself). They are defined once, here and in
`ebus_plant.scenario_wiring`: the nodes declare them from these tables
(`ebus_msgs_py.ecu_node.declare_run_params`) and the batch engine splits a node's flat
parameters with `split_run_params` before it loads the calibration, so neither spells the
names again.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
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
