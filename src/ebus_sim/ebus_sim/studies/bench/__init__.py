"""Where the time goes (`ebus bench`), measured (never asserted in tests).

Prints, for this machine: the CAN codec cost per frame, one plant step, the rclpy hop latency
with the executor the graph uses (in one process and between two processes), the graph's
message traffic per cycle (counted in a run), and the lockstep real-time factor (simulated s /
wall s) of the 50 km/h wet stop in one process, with one process per node, and in the batch
engine, each graph figure next to the ceiling its message traffic allows (`ceilings`); the
sweep throughput (simulated seconds per wall second) on a Dask LocalCluster with two workers;
then every goal of the compiled core next to its figure (`goals`).
"""

from __future__ import annotations

import os
from typing import Any

from ebus_sim.studies.bench.constants import (
    BATCH_OUT_MARGINAL_GOAL,
    BENCH_SCENARIO,
    GRAPH_CEILING_SHARE_GOAL,
    GRAPH_PROCESSES_RTF_GOAL,
    MARGINAL_LONG,
    MARGINAL_SHORT,
    SWEEP_GOAL,
    machine,
)
from ebus_sim.studies.bench.engines import (
    batch_marginal_rtf,
    batch_rtf,
    batch_startup,
    fastest_run,
    graph_rtf,
    sweep_throughput,
)
from ebus_sim.studies.bench.goals import format_goals
from ebus_sim.studies.bench.hops import cross_process_hop_us, one_hop_latency_us
from ebus_sim.studies.bench.micro import (
    codec_us_per_frame,
    compiled_plant_load_s,
    plant_us_per_step,
)
from ebus_sim.studies.bench.traffic import ceilings, graph_traffic, replay_traffic


def run_bench(quick: bool = False, processes: bool = True) -> dict[str, Any]:
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.experimental import EventsExecutor

    res: dict[str, Any] = {"machine": machine()}
    res["codec_us_per_frame_worst"] = codec_us_per_frame(500 if quick else 2000)
    from ebus_plant import compiled

    res["plant_interpreted_us_per_step"] = plant_us_per_step(100 if quick else 300, False)
    if compiled.available():
        res["plant_us_per_step"] = plant_us_per_step(100 if quick else 300)
        res["compiled_plant_load_s"] = compiled_plant_load_s(1 if quick else 3)
    trips = 300 if quick else 2000
    res["traffic"], traffic = graph_traffic()
    # the hops, the batch engine and the graph alternately, so that a busy minute on this shared
    # machine does not fall on one of them only (a ceiling and the figure it is set against are
    # measured minutes apart at most); the fastest of each counts
    runs: dict[str, list[Any]] = {
        k: [] for k in ("hop", "replay", "cross", "batch", "in", "per_node")
    }
    for i in range(1 if quick else 3):
        runs["hop"].append(one_hop_latency_us(EventsExecutor, trips))
        runs["replay"].append(replay_traffic(traffic, 100 if quick else 300, 1))
        if processes:
            runs["cross"].append(cross_process_hop_us(trips // 2, 1))
        runs["batch"].append(batch_rtf())
        runs["in"].append(graph_rtf(False))
        if processes and i < 2:
            runs["per_node"].append(graph_rtf(True))
    res["hop_latency_us"] = {
        "events": min(runs["hop"]),
        "single_threaded": one_hop_latency_us(SingleThreadedExecutor, trips),
        "runs": len(runs["hop"]),
    }
    res["replay"] = min(runs["replay"], key=lambda r: r["ms"]) | {"repeats": len(runs["replay"])}
    if processes:
        best = min(runs["cross"], key=lambda r: r["one_way_us"])
        res["hop_cross_process"] = best | {"repeats": len(runs["cross"])}
    res["batch"] = fastest_run(runs["batch"])
    res["graph_in_process"] = fastest_run(runs["in"])
    if processes:
        res["graph_processes"] = fastest_run(runs["per_node"])
    res["batch_marginal"] = batch_marginal_rtf(2 if quick else 5)
    res["batch_marginal_out"] = batch_marginal_rtf(2 if quick else 5, out=True)
    res["batch_startup"] = batch_startup(1 if quick else 3)
    res["ceilings"] = ceilings(
        res["traffic"],
        res["hop_latency_us"]["events"],
        res["batch"]["ms"],
        res.get("hop_cross_process"),
        os.cpu_count() or 1,
        res["replay"]["ms"],
    )
    reached = {"graph_in_process": "in_process", "graph_processes": "processes"}
    for key, which in reached.items():
        if key in res:
            c = res["ceilings"][which]
            rtf = res[key]["rtf"]
            for name in [k for k in c if k.endswith(("rclpy_only", "with_compute"))]:
                c[f"reached_{name}"] = rtf / c[name]
    res["graph_vs_batch_wall_ratio"] = res["graph_in_process"]["wall_s"] / res["batch"]["wall_s"]
    res["sweep"] = sweep_throughput(quick)
    return res


def format_bench(r: dict[str, Any]) -> str:
    lines = [
        f"machine: {r['machine']}",
        f"CAN codec (encode+E2E+pack+unpack+check+decode), worst frame: "
        f"{r['codec_us_per_frame_worst']:.1f} us   (target <= 50 us)",
    ]
    ref = r.get("plant_interpreted_us_per_step")
    if "plant_us_per_step" in r and ref:
        lines.append(
            f"plant step (1 kHz, all models): compiled {r['plant_us_per_step']:.1f} us, "
            f"interpreted {ref:.1f} us, {ref / r['plant_us_per_step']:.0f}x   "
            "(target <= 40 us)"
        )
        if "compiled_plant_load_s" in r:
            lines.append(
                f"  the compiled plant costs a process {r['compiled_plant_load_s']:.2f} s once "
                "(importing numba, loading the cycle from its cache)"
            )
    else:
        step = r.get("plant_us_per_step", ref)
        lines.append(f"plant step (1 kHz, all models): {step:.1f} us   (target <= 40 us)")
    hop = r["hop_latency_us"]
    lines.append(
        f"rclpy hop in one process: EventsExecutor {hop['events']:.0f} us, "
        f"SingleThreadedExecutor {hop['single_threaded']:.0f} us"
    )
    if "hop_cross_process" in r:
        x = r["hop_cross_process"]
        lines.append(
            f"rclpy hop between two processes (EventsExecutor): {x['one_way_us']:.0f} us one way, "
            f"{x['cpu_us_per_hop']:.0f} us CPU a hop (both ends)"
        )
    if "traffic" in r:
        t = r["traffic"]
        rec = t["by_node"].get("ebus_recorder", {})
        lines.append(
            f"graph traffic per 10 ms cycle, counted in a run: {t['publications']:.1f} "
            f"publications, {t['deliveries']:.1f} deliveries ({rec.get('deliveries', 0.0):.1f} to "
            f"the MCAP recorder; {t['raw_deliveries']:.1f} raw: the recorder's and the ECUs' CAN)"
        )
        rec = rec.get("callback_ms", 0.0)
        lines.append(
            f"  that run, a cycle: {t['wall_ms']:.2f} ms wall = the nodes' own work "
            f"{t['nodes_own_ms']:.2f} ms (in their callbacks less publish; the recorder's "
            f"{rec:.2f} ms) + rclpy {t['rclpy_ms']:.2f} ms (publish, take, deserialise, dispatch)"
        )
    for key, label in (
        ("batch", "batch engine"),
        ("graph_in_process", "graph, one process"),
        ("graph_processes", "graph, one process per node"),
    ):
        if key in r:
            v = r[key]
            lines.append(
                f"{label:30s} {BENCH_SCENARIO}: {v['sim_s']:.2f} s simulated in "
                f"{v['wall_s']:.2f} s wall, real-time factor {v['rtf']:.1f}"
            )
            lines.extend(_ceiling_lines(r, key))
    if "batch_marginal" in r:
        m = r["batch_marginal"]
        lines.append(
            f"batch engine, marginal real-time factor {m['rtf']:.1f} (by CPU time "
            f"{m['rtf_cpu']:.1f})   (goal >= {m['goal']:.0f})"
        )
        lines.append(
            f"  = (sim long - sim short) / (wall long - wall short), start-up cancels: "
            f"{MARGINAL_LONG} {m['long_sim_s']:.2f} s - {MARGINAL_SHORT} {m['short_sim_s']:.2f} s"
            f" simulated, fastest of {m['repeats']} runs each"
        )
    if "batch_marginal_out" in r:
        m = r["batch_marginal_out"]
        lines.append(
            f"batch engine with --out (recording the MCAP), marginal real-time factor "
            f"{m['rtf']:.1f} (by CPU time {m['rtf_cpu']:.1f}), the same stops   "
            f"(goal >= {BATCH_OUT_MARGINAL_GOAL:.0f})"
        )
    if "batch_startup" in r:
        lines.append(
            f"batch start-up, a fresh process to the end of a one-cycle run (warm cache): "
            f"{r['batch_startup']['wall_s']:.2f} s, fastest of {r['batch_startup']['repeats']}"
        )
    lines.append(f"graph / batch wall-time ratio: {r['graph_vs_batch_wall_ratio']:.1f}")
    if "sweep" in r:
        s = r["sweep"]
        lines.append(
            f"sweep, LocalCluster {s['workers']} workers: {s['points']} stops of 3 s, "
            f"{s['sim_s']:.0f} s simulated in {s['wall_s']:.1f} s wall = "
            f"{s['sim_s_per_wall_s']:.1f} simulated s per wall s   (goal >= {SWEEP_GOAL:.0f}; "
            f"cluster start-up {s['startup_s']:.1f} s not counted"
            + (f"; {s['failed']} points FAILED" if s["failed"] else "")
            + ")"
        )
    lines.extend(format_goals(r))
    return "\n".join(lines)


def _ceiling_lines(r: dict[str, Any], key: str) -> list[str]:
    """The ceiling lines under a graph figure (`ceilings`)."""
    c = r.get("ceilings", {})
    if key == "graph_in_process" and "in_process" in c:
        v = c["in_process"]
        hop = r["hop_latency_us"]["events"]
        return [
            f"  ceiling, rclpy only: {v['rclpy_only']:.1f} ({r['traffic']['deliveries']:.1f} "
            f"deliveries x {hop:.0f} us hop = {v['rclpy_ms']:.2f} ms a cycle), "
            f"{v['reached_rclpy_only']:.0%} reached   (goal >= {GRAPH_CEILING_SHARE_GOAL:.0%})",
            f"  ceiling with the batch engine's compute (+{v['compute_ms']:.2f} ms a cycle): "
            f"{v['with_compute']:.1f}, {v['reached_with_compute']:.0%} reached",
        ] + (
            [
                f"  with the cycle's own messages replayed between idle nodes "
                f"({v['replay_ms']:.2f} ms a cycle): rclpy only {v['replay_rclpy_only']:.1f}, "
                f"{v['reached_replay_rclpy_only']:.0%} reached; with the batch engine's compute "
                f"{v['replay_with_compute']:.1f}, {v['reached_replay_with_compute']:.0%} reached"
            ]
            if "replay_ms" in v
            else []
        )
    if key == "graph_processes" and "processes" in c:
        v = c["processes"]
        return [
            f"  ceiling, rclpy only: {v['rclpy_only']:.1f} (critical path plant -> "
            f"{v['ecu_on_path']} -> plant {v['chain_ms']:.2f} ms a cycle, all messages' CPU on "
            f"{v['cores']} cores {v['cpu_ms']:.2f} ms), {v['reached_rclpy_only']:.0%} reached",
            f"  ceiling with the nodes' own work (path {v['chain_with_compute_ms']:.2f} ms, CPU "
            f"{v['cpu_with_compute_ms']:.2f} ms a cycle): {v['with_compute']:.1f}, "
            f"{v['reached_with_compute']:.0%} reached   (goal: real-time factor >= "
            f"{GRAPH_PROCESSES_RTF_GOAL:.0f})",
        ]
    return []
