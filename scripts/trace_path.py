"""The path a scenario takes through our modules in the batch engine: rooms, climbs, returns.

Usage: .venv/bin/python scripts/trace_path.py [SCENARIO] [--strategy NAME] [--cycles N]
                                              [--calls]

Runs `engines.batch.run_batch(scenario, strategy)` under `sys.setprofile` and records the module
of every Python call into our packages (ebus_*), at any depth; calls made while a module is
being imported are left out (import-time code is not the scenario's path). Consecutive calls in
the same module are one visit of that room. The cycle loop runs the same path every cycle, so
it is one room, ``[cycle loop]``: from the first call of the plant's ``sense`` (the first thing
a lockstep cycle does) to the last call of its ``finished`` (the loop's exit test); the run is
cut to ``--cycles`` cycles (default 3) to keep the trace short. Then:

- rooms visited: the visits in order (a room visited twice counts twice);
- climbs: visits that go up a row of the layer table of docs/ARCHITECTURE.md from the visit
  before (the cycle loop counts as layer 2, the ECUs and the plant);
- returns: visits of a room already visited and left before;
- the parameter handling: how often a parameter file is read, a calibration loaded, a node's
  flat parameters split and frame faults parsed from JSON, and from which rooms.

A measurement, not a test: it prints, it does not assert. ``--calls`` also prints, per visit,
the first function called in it.
"""

from __future__ import annotations

import argparse
import itertools
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OURS = ("ebus_msgs_py", "ebus_plant", "ebus_bcu", "ebus_mcu", "ebus_vcu", "ebus_sim")
LOOP = "[cycle loop]"
LOOP_LAYER = 2
#: The parameter handling whose calls are counted, with the rooms that call it.
HANDLING = {
    ("ebus_msgs_py.params", "read_params_file"): "parameter file read",
    ("ebus_msgs_py.params", "load"): "calibration loaded",
    ("ebus_msgs_py.run_params", "split_run_params"): "flat parameters split",
    ("ebus_msgs_py.ecu_runtime", "parse_frame_faults"): "frame faults parsed from JSON",
}


def layer_table() -> list[tuple[int, str]]:
    """(layer, module prefix) rows of the layer table in docs/ARCHITECTURE.md."""
    text = (ROOT / "docs" / "ARCHITECTURE.md").read_text(encoding="utf-8")
    section = text.split("## Layers", 1)[1].split("\n## ", 1)[0]
    rows = []
    for line in section.splitlines():
        m = re.match(r"\|\s*(\d+)\s[^|]*\|([^|]*)\|", line)
        if m:
            rows += [(int(m.group(1)), p) for p in re.findall(r"`([\w.]+)`", m.group(2))]
    return rows


def layer_of(module: str, table: list[tuple[int, str]]) -> int:
    """The layer of ``module``: the row of its longest matching prefix."""
    if module == LOOP:
        return LOOP_LAYER
    hits = [(len(p), layer) for layer, p in table if module == p or module.startswith(p + ".")]
    if not hits:
        raise SystemExit(f"{module}: in no row of the layer table")
    return max(hits)[1]


def _ours(frame) -> bool:
    return frame.f_globals.get("__name__", "").split(".", 1)[0] in OURS


def _depth(frame, top: str) -> int:
    """How many of our frames ``frame`` is below the (innermost) frame of function ``top``."""
    depth = 0
    while frame is not None and frame.f_code.co_name != top:
        depth += _ours(frame)
        frame = frame.f_back
    return depth


def _caller(frame) -> str:
    """The module of the nearest of our frames that called ``frame``."""
    frame = frame.f_back
    while frame is not None and not _ours(frame):
        frame = frame.f_back
    return frame.f_globals["__name__"] if frame is not None else ""


def record(run, top: str, max_depth: int | None) -> tuple[list[tuple[str, str]], list]:
    """(module, function) of every call into our modules while ``run()`` runs, at most
    ``max_depth`` of our frames below function ``top`` (None: at any depth); and (function,
    calling module) of every call (at any depth) of the parameter handling, `HANDLING`."""
    calls: list[tuple[str, str]] = []
    handling: list[tuple[tuple[str, str], str]] = []
    importing = [0]

    def profile(frame, event, _arg) -> None:
        if event not in ("call", "return"):
            return
        code = frame.f_code
        if code.co_name == "<module>":
            importing[0] += 1 if event == "call" else -1
            return
        if event != "call" or importing[0] or not _ours(frame):
            return
        func = (frame.f_globals["__name__"], code.co_qualname)
        if func in HANDLING:
            handling.append((func, _caller(frame)))
        if max_depth is None or _depth(frame, top) <= max_depth:
            calls.append(func)

    sys.setprofile(profile)
    try:
        run()
    finally:
        sys.setprofile(None)
    return calls, handling


def fold_loop(calls: list[tuple[str, str]]) -> list[tuple[str, str]]:
    """The calls with the cycle loop (first ``sense`` .. last ``finished`` of the plant's
    simulator) as one call into the room `LOOP`."""
    sim = "ebus_plant.simulator"
    starts = [i for i, c in enumerate(calls) if c == (sim, "PlantSimulator.sense")]
    ends = [i for i, c in enumerate(calls) if c == (sim, "PlantSimulator.finished")]
    if not starts or not ends:
        raise SystemExit("no cycle loop found (the plant's sense / finished were not called)")
    return [*calls[: starts[0]], (LOOP, ""), *calls[ends[-1] + 1 :]]


def visits(calls: list[tuple[str, str]]) -> list[tuple[str, str]]:
    """Consecutive calls in one module as one visit: (room, the first function called)."""
    out: list[tuple[str, str]] = []
    for module, func in calls:
        if not out or out[-1][0] != module:
            out.append((module, func))
    return out


def figures(rooms: list[str], table: list[tuple[int, str]]) -> tuple[int, int, int]:
    """(rooms visited, climbs, returns) of a sequence of visits."""
    layers = [layer_of(r, table) for r in rooms]
    climbs = sum(1 for a, b in itertools.pairwise(layers) if b > a)
    returns = sum(1 for i, r in enumerate(rooms) if r in rooms[:i])
    return len(rooms), climbs, returns


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario", nargs="?", default="wet_asphalt_50_laden")
    ap.add_argument("--strategy", default="proposed")
    ap.add_argument("--cycles", type=int, default=3, help="cycles to run (default 3)")
    ap.add_argument("--depth", type=int, help="only calls this many of our frames below run_batch")
    ap.add_argument("--calls", action="store_true", help="print the first call of each visit")
    args = ap.parse_args()

    from ebus_sim.config.scenario import load
    from ebus_sim.engines.batch import run_batch

    scenario, _ = load(args.scenario)
    from ebus_msgs_py.topics import CYCLE_S

    # the loop's exit test ends the run after --cycles cycles (no validation: same scenario)
    cut = scenario.model_copy(update={"duration_s": (args.cycles - 1) * CYCLE_S})
    calls, handling = record(lambda: run_batch(cut, args.strategy), "run_batch", args.depth)
    path = visits(fold_loop(calls))
    table = layer_table()
    rooms = [r for r, _ in path]
    for i, (room, func) in enumerate(path, 1):
        seen = " (again)" if room in rooms[: i - 1] else ""
        first = f"  {func}" if args.calls and func else ""
        print(f"{i:3d}  L{layer_of(room, table)}  {room}{seen}{first}")
    n, climbs, returns = figures(rooms, table)
    print(f"\n{args.scenario} / {args.strategy}: {n} rooms visited ({len(set(rooms))} distinct), ")
    print(f"climbs back up a layer {climbs} times, returns to a room it had left {returns} times")
    print("\nparameter handling (calls at any depth, and the rooms that make them):")
    for func, what in HANDLING.items():
        by = sorted({c for f, c in handling if f == func})
        n_calls = sum(1 for f, _ in handling if f == func)
        print(f"  {what}: {n_calls}" + (f"  (from {', '.join(by)})" if by else ""))


if __name__ == "__main__":
    main()
