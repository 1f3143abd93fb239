#!/usr/bin/env python3
"""Benchmark: encode + E2E protect + SocketCAN pack + unpack + E2E check + decode, per frame.

Prints microseconds per frame for every frame of the DBC (median of repeats) and the machine.
"""

from __future__ import annotations

import os
import platform
import statistics
import time

from ebus_msgs_py.can import E2E_SIGNALS, matrix, pack_can_frame, unpack_can_frames


def bench(name: str, n: int = 2000, repeats: int = 5) -> float:
    can = matrix()
    spec = can.frame(name)
    values = {
        k: (s.minimum + s.maximum) / 2 for k, s in spec.signals.items() if k not in E2E_SIGNALS
    }
    results = []
    for _ in range(repeats):
        chk = can.checker(name)
        t0 = time.perf_counter()
        for i in range(n):
            raw = pack_can_frame(spec.frame_id, can.encode(name, values, i))
            ((fid, data),) = unpack_can_frames(raw)
            chk.check(data, i * 10_000_000)
            can.decode(fid, data)
        results.append((time.perf_counter() - t0) / n * 1e6)
    return statistics.median(results)


def main() -> None:
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"Python {platform.python_version()}"
    )
    worst = 0.0
    for name in sorted(matrix().frames):
        us = bench(name)
        worst = max(worst, us)
        print(f"{name:24s} {us:6.1f} us per frame (encode+E2E+pack+unpack+check+decode)")
    print(f"worst {worst:.1f} us (target <= 50 us)")


if __name__ == "__main__":
    main()
