"""`ebus run` (one scenario through the graph or the batch engine) and `ebus demo`."""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import sys
import tempfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ebus_sim.scenario import STRATEGIES, Scenario, load

DEMO_SCENARIO = "wet_asphalt_50_laden"


@dataclass
class RunOutcome:
    scenario: Scenario
    strategy: str
    metrics: dict[str, Any]
    mcap: Path | None
    wall_s: float
    sim_s: float
    engine: str
    mode: str
    processes: bool
    series: Any = None  # metrics.RunSeries of the run

    @property
    def real_time_factor(self) -> float:
        return self.sim_s / self.wall_s if self.wall_s > 0 else float("inf")


def run_parameters_json(scenario: Scenario, strategy: str, mode: str, overrides=None) -> str:
    from ebus_sim.graph import node_parameters

    params = node_parameters(scenario, strategy, mode, overrides)
    return json.dumps(params, sort_keys=True, default=str)


def run_scenario(
    scenario_ref: str,
    strategy: str | None = None,
    out: str | os.PathLike | None = None,
    mode: str = "lockstep",
    processes: bool = False,
    engine: str = "graph",
    progress: bool = False,
    domain_id: int | None = None,  # None: a private domain reserved for this run
    overrides: Mapping[str, Mapping[str, Any]] | None = None,
) -> RunOutcome:
    """Run one scenario and return its metrics (and the MCAP path when recorded)."""
    scenario, text = load(scenario_ref)
    strategy = strategy or scenario.strategy
    if strategy not in STRATEGIES:
        raise ValueError(f"unknown strategy {strategy!r}; choose one of {', '.join(STRATEGIES)}")
    if engine == "batch":
        from ebus_sim.batch import run_batch

        res = run_batch(scenario, strategy, overrides=overrides)
        return RunOutcome(
            scenario,
            strategy,
            res.metrics,
            None,
            res.wall_s,
            res.sim_s,
            "batch",
            "lockstep",
            False,
            res.series,
        )
    from ebus_sim.domains import isolated_env, release, reserve_domain_id
    from ebus_sim.graph import run_in_process, run_processes
    from ebus_sim.metrics import compute_metrics, series_from_mcap
    from ebus_sim.recorder import Recorder

    own_domain = domain_id is None
    if own_domain:  # a private domain: no cross-talk with other runs or tests on this machine
        domain_id = reserve_domain_id()
    tmpdir = None
    if out is None:
        tmpdir = tempfile.TemporaryDirectory(prefix="ebus_run_")
        out_path = Path(tmpdir.name) / f"{scenario.name}_{strategy}.mcap"
    else:
        out_path = Path(out)
        out_path.parent.mkdir(parents=True, exist_ok=True)
    metadata = {
        "scenario": text,
        "strategy": strategy,
        "parameters": run_parameters_json(scenario, strategy, mode, overrides),
    }
    try:
        if processes:
            res = run_processes(
                scenario,
                strategy,
                mode,
                record_to=out_path,
                metadata=metadata,
                env=isolated_env(domain_id),
                progress=progress,
                overrides=overrides,
            )
        else:
            res = run_in_process(
                scenario,
                strategy,
                mode,
                recorder_factory=lambda ctx: Recorder(
                    out_path, metadata=metadata, lockstep=mode == "lockstep", context=ctx
                ),
                progress=progress,
                domain_id=domain_id,
                overrides=overrides,
            )
        series = series_from_mcap(out_path)
        metrics = compute_metrics(series)
        sim_s = res.sim_s if res.sim_s == res.sim_s else float(series.t_s[-1])
        return RunOutcome(
            scenario,
            strategy,
            metrics,
            None if tmpdir else out_path,
            res.wall_s,
            sim_s,
            "graph",
            mode,
            processes,
            series,
        )
    finally:
        if tmpdir is not None:
            tmpdir.cleanup()
        if own_domain:
            release(domain_id)


def summary(o: RunOutcome) -> str:
    """One screen of the metrics."""
    m = o.metrics

    def f(key: str, unit: str = "", fmt: str = "{:.3f}") -> str:
        v = m.get(key)
        return "n/a" if v is None else fmt.format(v) + (f" {unit}" if unit else "")

    slips = m.get("max_slip") or {}
    lines = [
        f"scenario {o.scenario.name}  strategy {o.strategy}  engine {o.engine}"
        + (f" ({o.mode}{', processes' if o.processes else ''})" if o.engine == "graph" else ""),
        f"  stopping distance  {f('stopping_distance_m', 'm', '{:.2f}')}"
        f"   stopping time {f('stopping_time_s', 's', '{:.2f}')}",
        f"  MFDD               {f('mfdd_mps2', 'm/s^2', '{:.2f}')}"
        f"   z_AL {f('z_al')}   epsilon {f('epsilon')}",
        f"  regen energy       {f('regen_energy_j', 'J', '{:.0f}')} (battery terminals, + = charged)",
        f"  slip rms           {f('slip_rms')}   max slip "
        + " ".join(f"{k} {v:.2f}" for k, v in slips.items() if v is not None),
        f"  wheel lock         {f('wheel_lock_s', 's', '{:.2f}')}"
        f"   ABS active {f('abs_active_s', 's', '{:.2f}')}",
        f"  yaw rate max       {f('yaw_rate_max_rps', 'rad/s')}"
        f"   lateral offset {f('lateral_offset_m', 'm', '{:.2f}')}"
        f"   steering max {f('steering_max_deg', 'deg', '{:.1f}')}",
        f"  wall {o.wall_s:.2f} s for {o.sim_s:.2f} s simulated (real-time factor "
        f"{o.real_time_factor:.1f})",
    ]
    if o.mcap:
        lines.append(f"  recording {o.mcap}")
    return "\n".join(lines)


def parse_overrides(texts: list[str] | None) -> dict[str, dict[str, Any]]:
    """``--param NODE.NAME=VALUE`` (repeatable) -> {node: {name: value}}; one value each."""
    from ebus_sim.sweep import parse_param

    out: dict[str, dict[str, Any]] = {}
    for text in texts or []:
        node, name, values = parse_param(text)
        if len(values) != 1:
            raise ValueError(f"--param {text!r}: one value per run (a grid is `ebus sweep`)")
        out.setdefault(node, {})[name] = values[0]
    return out


def _cmd_run(args: argparse.Namespace) -> int:
    outcome = run_scenario(
        args.scenario,
        args.strategy,
        args.out,
        args.mode,
        args.processes,
        args.engine,
        progress=sys.stderr.isatty() or args.progress,
        overrides=parse_overrides(args.param) or None,
    )
    if args.metrics:
        from ebus_sim.metrics import write_metrics_json

        write_metrics_json(outcome.metrics, args.metrics)
    print(summary(outcome))
    return 0


def _cmd_demo(args: argparse.Namespace) -> int:
    from ebus_sim.report import write_report

    stamp = dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    out_dir = Path(args.out or Path("runs") / f"demo-{stamp}")
    out_dir.mkdir(parents=True, exist_ok=True)
    mcaps = []
    for strategy in STRATEGIES:
        print(
            f"[{len(mcaps) + 1}/{len(STRATEGIES)}] {args.scenario} with {strategy}", file=sys.stderr
        )
        mcap = out_dir / f"{args.scenario}_{strategy}.mcap"
        outcome = run_scenario(args.scenario, strategy, mcap, progress=True)
        from ebus_sim.metrics import write_metrics_json

        write_metrics_json(outcome.metrics, out_dir / f"{args.scenario}_{strategy}.json")
        print(summary(outcome))
        mcaps.append(mcap)
    write_report(mcaps, out_dir / "report")
    print(
        f"\ndemo written to {out_dir.resolve()}: MCAP per strategy (open in Foxglove), "
        f"metrics JSON, report/ (figures + report.md)"
    )
    return 0


def _cmd_launch(args: argparse.Namespace) -> int:
    from ebus_sim.graph import run_processes

    scenario, _ = load(args.scenario)
    strategy = args.strategy or scenario.strategy
    print(
        f"ebus launch: plant, bcu, mcu, vcu as separate processes ({args.mode}); the graph "
        f"ends with the run or on Ctrl-C. To record it, start `ebus record --out F.mcap` "
        f"first in another terminal and pass --wait-recorders 1.",
        file=sys.stderr,
    )
    res = run_processes(
        scenario,
        strategy,
        args.mode,
        external_recorders=args.wait_recorders,
        overrides=parse_overrides(args.param) or None,
    )
    print(f"ebus launch: run ended after {res.wall_s:.2f} s wall", file=sys.stderr)
    return 0


def _add_param_option(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--param",
        action="append",
        metavar="NODE.NAME=VALUE",
        help="set a node parameter for this run (repeatable), e.g. plant.sensor.accel_bias_mps2=0.3",
    )


def add_parser(sub) -> None:
    p = sub.add_parser("run", help="run one scenario through the node graph (or batch engine)")
    p.add_argument("scenario", help="scenario file or shipped name (`ebus scenarios`)")
    p.add_argument("--strategy", choices=STRATEGIES, help="overrides the scenario's strategy")
    p.add_argument("--out", help="write the MCAP recording here")
    p.add_argument("--metrics", help="write the metrics JSON here")
    p.add_argument("--mode", choices=("lockstep", "realtime"), default="lockstep")
    p.add_argument("--processes", action="store_true", help="one OS process per node")
    p.add_argument(
        "--engine",
        choices=("graph", "batch"),
        default="graph",
        help="graph: ROS 2 nodes; batch: the same pure steps without ROS",
    )
    p.add_argument("--progress", action="store_true", help="show progress even when piped")
    _add_param_option(p)
    p.set_defaults(func=_cmd_run)
    p = sub.add_parser(
        "launch",
        help="start the graph as one process per node (like ECUs on "
        "a bench) and leave recording to `ebus record`",
    )
    p.add_argument("scenario")
    p.add_argument("--strategy", choices=STRATEGIES)
    p.add_argument("--mode", choices=("lockstep", "realtime"), default="realtime")
    p.add_argument(
        "--wait-recorders",
        type=int,
        default=0,
        metavar="N",
        help="start only once N recorders (`ebus record`, started first) subscribed",
    )
    _add_param_option(p)
    p.set_defaults(func=_cmd_launch)
    p = sub.add_parser("demo", help="the default demo: one stop with every strategy + report")
    p.add_argument("--scenario", default=DEMO_SCENARIO)
    p.add_argument("--out", help="output folder (default: a fresh runs/demo-<time>/)")
    p.set_defaults(func=_cmd_demo)
