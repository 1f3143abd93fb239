"""What a Dask worker runs for one sweep point (`run_point`), and what it keeps per process.

A worker process parses the shipped parameter files once (the loader's own cache,
`ebus_msgs_py.params`: each run gets its own copy) and computes the code version once
(`code_version`); `warm_worker` does that and loads the compiled plant before the first point.
`run_point` never raises: a failure (an exception, or the point's timeout) is returned as the
point's ``error``.

The timeout is enforced inside the worker: a timer thread raises `PointTimeout` in the thread
running the point (CPython's PyThreadState_SetAsyncExc), which the pure-Python engines see at
their next bytecode, so a stuck point frees its worker for the next one.
"""

from __future__ import annotations

import ctypes
import functools
import hashlib
import os
import socket
import tempfile
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from importlib import metadata
from pathlib import Path
from typing import Any

PACKAGES = ("ebus_msgs_py", "ebus_plant", "ebus_bcu", "ebus_mcu", "ebus_vcu", "ebus_sim")
SOURCE_SUFFIXES = (".py", ".dbc", ".yaml")


class PointTimeout(Exception):
    """A point ran longer than its timeout_s."""


@functools.cache
def code_version() -> str:
    """``<ebus_sim version>+<sha256 of the packages' sources and the parameter folder>``.

    The sources are every .py, .dbc and .yaml file of the six ebus packages as imported (an
    editable checkout or an install) plus ebus_abs_ws/params; a changed line anywhere changes the
    version, so `--resume` never mixes results of different code.
    """
    import importlib

    from ebus_sim.config.scenario import workspace_dir

    h = hashlib.sha256()
    roots = [Path(importlib.import_module(p).__file__).parent for p in PACKAGES]
    roots.append(workspace_dir() / "params")
    for root in roots:
        for f in sorted(root.rglob("*")):
            if f.suffix in SOURCE_SUFFIXES and f.is_file() and "__pycache__" not in f.parts:
                h.update(f"{root.name}/{f.relative_to(root)}\0".encode())
                h.update(f.read_bytes())
    try:
        version = metadata.version("ebus_sim")
    except metadata.PackageNotFoundError:
        version = "0"
    return f"{version}+{h.hexdigest()[:12]}"


@contextmanager
def point_timeout(seconds: float | None) -> Iterator[None]:
    """Raise `PointTimeout` in this thread if the block runs longer than ``seconds``."""
    if not seconds:
        yield
        return
    tid = threading.get_ident()
    lock = threading.Lock()
    state = {"done": False, "fired": False}

    def fire() -> None:
        with lock:
            if not state["done"]:
                state["fired"] = True
                ctypes.pythonapi.PyThreadState_SetAsyncExc(
                    ctypes.c_ulong(tid), ctypes.py_object(PointTimeout)
                )

    timer = threading.Timer(seconds, fire)
    timer.daemon = True
    timer.start()
    try:
        yield
    finally:
        with lock:
            state["done"] = True
            if state["fired"]:  # raised or still pending: clear a pending one
                ctypes.pythonapi.PyThreadState_SetAsyncExc(ctypes.c_ulong(tid), None)
        timer.cancel()


def _jsonable(v: Any) -> Any:
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_jsonable(x) for x in v]
    if hasattr(v, "item") and callable(v.item):  # numpy scalar
        return v.item()
    return v


def _run(task: dict[str, Any]) -> tuple[dict[str, Any], float]:
    from ebus_sim.config.parameters import parse_overrides
    from ebus_sim.config.scenario import parse

    overrides = parse_overrides(task["param_texts"]) or None
    if task["engine"] == "batch":
        from ebus_sim.engines.batch import run_batch

        scenario = parse(task["scenario_text"], default_name=task["scenario_name"])
        with point_timeout(task["timeout_s"]):
            res = run_batch(scenario, task["strategy"], overrides=overrides)
        return res.metrics, res.sim_s
    from ebus_sim.engines.runner import run_scenario

    with tempfile.TemporaryDirectory(prefix="ebus_sweep_") as tmp:
        path = Path(tmp) / f"{task['scenario_name']}.yaml"
        path.write_text(task["scenario_text"])
        with point_timeout(task["timeout_s"]):
            o = run_scenario(str(path), task["strategy"], engine="graph", overrides=overrides)
    return o.metrics, o.sim_s


def warm_worker() -> str:
    """What every point needs once per worker process, done before the first point (the sweep
    counts it as start-up): the engines' imports, the code version and the compiled kernels
    (the plant's cycle, the steps of the BCU, the MCU and the VCU: compiled, or loaded from
    numba's cache)."""
    from ebus_bcu import bcu
    from ebus_mcu import mcu
    from ebus_plant import compiled
    from ebus_sim.engines import batch  # noqa: F401 (the import is the work)
    from ebus_vcu import vcu

    if compiled.available():
        compiled.warm()
        bcu.prepare()
        mcu.prepare()
        vcu.prepare()
    return code_version()


def run_point(task: dict[str, Any]) -> dict[str, Any]:
    """Run one point (`Point.task`); its metrics or its error, never an exception."""
    t0 = time.perf_counter()
    out: dict[str, Any] = {
        "key": task["key"],
        "code_version": code_version(),
        "worker": f"{socket.gethostname()}:{os.getpid()}",
        "metrics": None,
        "sim_s": None,
        "error": None,
    }
    try:
        metrics, sim_s = _run(task)
        out["metrics"], out["sim_s"] = _jsonable(metrics), float(sim_s)
    except PointTimeout:
        out["error"] = f"timed out after {task['timeout_s']:g} s (timeout_s)"
    except Exception as exc:
        out["error"] = " ".join(f"{type(exc).__name__}: {exc}".split())
    out["wall_s"] = time.perf_counter() - t0
    return out
