"""Keep every core busy with other processes, for a bounded time (realtime-under-load tests).

`busy_cores` starts one spinning Python process per core (``os.cpu_count()``), each of which
ends by itself after ``max_s`` seconds even if the test dies; they are killed on exit. Each
spinner writes how many loop iterations it made (its share of a core) when it stops, so a test
can show the load was real.
"""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys
from collections.abc import Iterator
from dataclasses import dataclass, field

_SPIN = """
import signal, sys, time
n, end = 0, time.monotonic() + float(sys.argv[1])
stop = []
signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
print("ready", flush=True)
while not stop and time.monotonic() < end:
    n += 1
print(n, flush=True)
"""


@dataclass
class Load:
    processes: list[subprocess.Popen] = field(default_factory=list)
    iterations: list[int] = field(default_factory=list)  # per spinner, filled on exit
    outlived: bool = True  # every spinner was still spinning when the block ended


@contextlib.contextmanager
def busy_cores(max_s: float = 120.0, n: int | None = None) -> Iterator[Load]:
    load = Load()
    try:
        for _ in range(n or os.cpu_count() or 1):
            p = subprocess.Popen(
                [sys.executable, "-c", _SPIN, str(max_s)], stdout=subprocess.PIPE, text=True
            )
            load.processes.append(p)
        for p in load.processes:  # each is spinning before the block starts
            assert p.stdout.readline().strip() == "ready"
        yield load
        load.outlived = all(p.poll() is None for p in load.processes)
    finally:
        for p in load.processes:
            if p.poll() is None:
                p.terminate()
        for p in load.processes:
            out, _ = p.communicate(timeout=10)
            with contextlib.suppress(ValueError):
                load.iterations.append(int(out.split()[-1]))
