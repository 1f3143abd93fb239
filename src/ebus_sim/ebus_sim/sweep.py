"""`ebus sweep`: a grid of scenarios x strategies x parameter values, one table out.

Runs through the batch engine by default (same numbers as the graph in lockstep, much faster);
``--engine graph`` runs every point through the ROS 2 graph. Writes ``sweep.csv`` and
``sweep.md`` (and one metrics JSON per point) to ``--out``.
"""

from __future__ import annotations

import argparse
import csv
import itertools
import json
import sys
from pathlib import Path
from typing import Any

import yaml

from ebus_sim.scenario import STRATEGIES

COLUMNS = (
    "stopping_distance_m",
    "mfdd_mps2",
    "z_al",
    "epsilon",
    "regen_energy_j",
    "slip_rms",
    "wheel_lock_s",
    "abs_active_s",
    "yaw_rate_max_rps",
    "lateral_offset_m",
)


def parse_param(text: str) -> tuple[str, str, list[Any]]:
    """``node.name=v1,v2,...`` -> (node, name, [values]) with YAML-typed values."""
    if "=" not in text or "." not in text.split("=", 1)[0]:
        raise ValueError(f"--param {text!r}: expected NODE.NAME=V1,V2,... (e.g. bcu.k_1_s=20,40)")
    key, values = text.split("=", 1)
    node, name = key.split(".", 1)
    vals = [yaml.safe_load(v) for v in values.split(",") if v != ""]
    if not vals:
        raise ValueError(f"--param {text!r}: no values")
    return node, name, vals


def grid(params: list[tuple[str, str, list[Any]]]) -> list[dict[str, dict[str, Any]]]:
    points = []
    for combo in itertools.product(*(p[2] for p in params)):
        ov: dict[str, dict[str, Any]] = {}
        for (node, name, _), v in zip(params, combo, strict=True):
            ov.setdefault(node, {})[name] = v
        points.append(ov)
    return points or [{}]


def _fmt(v: Any) -> str:
    if v is None:
        return "n/a"
    if isinstance(v, float):
        return f"{v:.3f}"
    return str(v)


def _cmd_sweep(args: argparse.Namespace) -> int:
    from ebus_sim.run_cmd import run_scenario

    params = [parse_param(p) for p in args.param or []]
    strategies = list(STRATEGIES) if "all" in args.strategies else args.strategies
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    points = list(itertools.product(args.scenarios, strategies, grid(params)))
    for i, (scenario, strategy, ov) in enumerate(points, 1):
        label = ", ".join(f"{n}.{k}={v}" for n, kv in ov.items() for k, v in kv.items())
        print(f"[{i}/{len(points)}] {scenario} {strategy} {label}", file=sys.stderr)
        o = run_scenario(scenario, strategy, engine=args.engine, overrides=ov)
        (out / f"point_{i:03d}.json").write_text(
            json.dumps(
                {"scenario": scenario, "strategy": strategy, "overrides": ov, "metrics": o.metrics},
                indent=1,
                default=str,
            )
        )
        rows.append(
            {
                "scenario": scenario,
                "strategy": strategy,
                "overrides": label,
                **{c: o.metrics.get(c) for c in COLUMNS},
            }
        )
    with open(out / "sweep.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    head = "| " + " | ".join(rows[0]) + " |"
    sep = "|" + "---|" * len(rows[0])
    body = ["| " + " | ".join(_fmt(v) for v in r.values()) + " |" for r in rows]
    (out / "sweep.md").write_text("\n".join([head, sep, *body]) + "\n")
    print("\n".join([head, sep, *body]))
    print(f"\nsweep written to {out.resolve()} (sweep.csv, sweep.md, point_*.json)")
    return 0


def add_parser(sub) -> None:
    p = sub.add_parser("sweep", help="grid of scenarios x strategies x parameter values")
    p.add_argument("--scenarios", nargs="+", required=True, help="scenario names or files")
    p.add_argument("--strategies", nargs="+", default=["proposed"], choices=(*STRATEGIES, "all"))
    p.add_argument(
        "--param",
        action="append",
        help="NODE.NAME=V1,V2,...: sweep a node parameter (repeatable: a grid)",
    )
    p.add_argument("--engine", choices=("batch", "graph"), default="batch")
    p.add_argument("--out", default="runs/sweep", help="output folder")
    p.set_defaults(func=_cmd_sweep)
