"""The small costs: one CAN frame through the codec, one plant step, loading the compiled plant."""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import time


def codec_us_per_frame(n: int = 2000) -> float:
    """Encode + E2E + SocketCAN pack/unpack + E2E check + decode, worst frame of the DBC."""
    from ebus_msgs_py.can import E2E_SIGNALS, matrix, pack_can_frame, unpack_can_frames

    can = matrix()
    worst = 0.0
    for name, spec in can.frames.items():
        values = {
            k: (s.minimum + s.maximum) / 2 for k, s in spec.signals.items() if k not in E2E_SIGNALS
        }
        chk = can.checker(name)
        can.decode(spec.frame_id, can.encode(name, values, 0))  # the CAN kernel loaded first
        t0 = time.perf_counter()
        for i in range(n):
            ((fid, data),) = unpack_can_frames(
                pack_can_frame(spec.frame_id, can.encode(name, values, i))
            )
            chk.check(data, i * 10_000_000)
            can.decode(fid, data)
        worst = max(worst, (time.perf_counter() - t0) / n * 1e6)
    return worst


def plant_us_per_step(cycles: int = 300, compiled: bool = True) -> float:
    """One 1 kHz plant step inside the cycle-level simulator, braking on wet asphalt: the
    compiled cycle's (ebus_plant.compiled: a tenth of a cycle, its state conversion included)
    or, ``compiled=False``, the same cycle interpreted."""
    from ebus_plant.compiled import ENV_SWITCH
    from ebus_plant.params import default_params_path, load_plant_params
    from ebus_plant.simulator import STEPS_PER_CYCLE, PlantSimulator

    p = load_plant_params(default_params_path("laden"))
    scen = {
        "initial_speed_kmh": 80,
        "road": {"surface": "wet_asphalt"},
        "driver": {"brake_at_s": 0.0, "pedal": 1.0, "pedal_rise_s": 0.15},
        "duration_s": 60,
    }
    runs = []
    switch = os.environ.get(ENV_SWITCH)
    os.environ[ENV_SWITCH] = "1" if compiled else "0"
    try:
        sims = [PlantSimulator(p, scen, 0.6) for _ in range(3)]
    finally:
        if switch is None:
            del os.environ[ENV_SWITCH]
        else:
            os.environ[ENV_SWITCH] = switch
    for sim in sims:
        cmds = [(1, 1, 1, 1), (0, 0, 0, 0), (-1, -1, -1, -1)]
        t0 = time.perf_counter()
        for k in range(cycles):
            sim.advance_cycle(cmds[k % 3], -500.0)
        runs.append((time.perf_counter() - t0) / (cycles * STEPS_PER_CYCLE) * 1e6)
    return statistics.median(runs)


def fresh_process_runs(code: str, repeats: int, *args: str) -> list[tuple[float, str]]:
    """``code`` run by ``repeats`` fresh interpreters (``args`` its argv): (wall time from
    before the interpreter starts to its exit, its stdout) of each."""
    out = []
    for _ in range(repeats):
        w0 = time.perf_counter()
        r = subprocess.run(
            [sys.executable, "-c", code, *args], capture_output=True, text=True, check=True
        )
        out.append((time.perf_counter() - w0, r.stdout))
    return out


def compiled_plant_load_s(repeats: int = 3) -> float:
    """What a fresh process pays before its first compiled plant cycle (importing numba, loading
    the cycle from numba's cache, ebus_plant.compiled.warm): the fastest of ``repeats`` fresh
    interpreters, each timing itself from before its first ebus_plant import."""
    code = (
        "import time; t0 = time.perf_counter(); from ebus_plant import compiled; "
        "compiled.available(); compiled.warm(); print(time.perf_counter() - t0)"
    )
    from ebus_plant import compiled

    compiled.warm()  # compile first if the cache is cold: the load is what is measured
    return min(float(stdout.split()[-1]) for _, stdout in fresh_process_runs(code, repeats))
