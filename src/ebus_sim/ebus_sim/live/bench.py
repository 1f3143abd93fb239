"""`ebus bench --live`: what serving a lockstep run live costs when no client is connected.

The in-process lockstep graph of the bench scenario, recorded, without and with ``--live``
(port 0, nobody connected), alternately so that a busy minute on a shared machine does not fall
on one side only; the fastest run of each counts (wall time from cycle 0 on, as `ebus bench`).
"""

from __future__ import annotations

from typing import Any


def live_overhead(repeats: int = 5) -> dict[str, Any]:
    from ebus_sim.engines.runner import run_scenario
    from ebus_sim.live.run import LiveOptions
    from ebus_sim.studies.bench import BENCH_SCENARIO

    walls: dict[str, list[float]] = {"without": [], "with_live": []}
    sim_s = 0.0
    for _ in range(repeats):
        for key, live in (("without", None), ("with_live", LiveOptions(port=0))):
            o = run_scenario(BENCH_SCENARIO, "proposed", live=live)
            walls[key].append(o.wall_s)
            sim_s = o.sim_s
    best = {k: min(v) for k, v in walls.items()}
    return {
        "scenario": BENCH_SCENARIO,
        "sim_s": sim_s,
        "runs": repeats,
        "wall_s": best,
        "rtf": {k: sim_s / v for k, v in best.items()},
        "slowdown": best["with_live"] / best["without"] - 1.0,
        "all_wall_s": walls,
    }


def format_live_overhead(r: dict[str, Any]) -> str:
    return "\n".join(
        [
            f"live server cost, lockstep graph in one process, {r['scenario']} "
            f"({r['sim_s']:.2f} s simulated, fastest of {r['runs']} each, no client connected):",
            f"  without --live   wall {r['wall_s']['without']:.3f} s   "
            f"real-time factor {r['rtf']['without']:.2f}",
            f"  with --live      wall {r['wall_s']['with_live']:.3f} s   "
            f"real-time factor {r['rtf']['with_live']:.2f}",
            f"  slowdown         {100 * r['slowdown']:+.1f} % (goal: at most +10 %)",
        ]
    )
