"""Compiled kernels (ebus_msgs_py.kernels): a first call compiles and says so, the next process
loads the cache, a change of a source compiles again (a stale cache is never used).

Each step is a fresh interpreter with its own numba cache directory (NUMBA_CACHE_DIR), running a
small kernel from a module written here, so that the project's own caches are not touched.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("numba")

KERNEL_MODULE = '''
def double(x):
    """A kernel: twice its input, element by element."""
    for i in range(len(x)):
        x[i] = 2.0 * x[i]
    return 0
'''

RUN = """
import sys
import numpy as np
sys.path.insert(0, sys.argv[1])
import kernel_under_test as m
from ebus_msgs_py import kernels
kernels.COMPILE_NOTE_S = float(sys.argv[2])
k = kernels.Kernel(m.double, (m,), "a test kernel", compile_s=7.0)
x = np.arange(3.0)
k.call(x)
stats = k.dispatcher().stats
print(x.tolist(), len(stats.cache_hits), len(stats.cache_misses))
"""


def run(tmp_path: Path, note_after_s: float) -> tuple[str, str]:
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"), EBUS_COMPILED="1")
    p = subprocess.run(
        [sys.executable, "-c", RUN, str(tmp_path), str(note_after_s)],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
    )
    assert p.returncode == 0, p.stderr
    return p.stdout.strip(), p.stderr


def test_compiles_once_says_so_and_recompiles_after_a_source_change(tmp_path) -> None:
    src = tmp_path / "kernel_under_test.py"
    src.write_text(KERNEL_MODULE, encoding="utf-8")

    out, err = run(tmp_path, 0.0)  # a cold cache; the note after 0 s: it is shown
    assert out == "[0.0, 2.0, 4.0] 0 1"  # compiled: one cache miss
    assert "ebus: compiling a test kernel (numba, about 7 s;" in err
    assert "EBUS_COMPILED=0 runs it interpreted instead" in err

    out, _ = run(tmp_path, 3.0)  # the next process: loaded from the cache (quickly: no note)
    assert out == "[0.0, 2.0, 4.0] 1 0"

    src.write_text(KERNEL_MODULE + "\n# a changed source\n", encoding="utf-8")
    out, _ = run(tmp_path, 60.0)  # the change: a new cache key, compiled again
    assert out == "[0.0, 2.0, 4.0] 0 1"
