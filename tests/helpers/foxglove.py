"""Foxglove's own npm libraries for tests (the Node package in tests/foxglove).

`foxglove_dir()` returns the installed package (``npm ci`` once if scripts/test.sh has not run
it) or skips the test when node or npm is absent, saying so; `mcap_check` runs its MCAP decoder;
`plain` (ebus_sim.live.plain) turns an rclpy message into the JSON shape the Node checks print,
so values decoded by Foxglove compare with ours by ``==``.
"""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path
from typing import Any

import pytest

from ebus_sim.live.plain import plain  # noqa: F401 (re-exported for the tests)

FOXGLOVE_DIR = Path(__file__).resolve().parents[1] / "foxglove"


def foxglove_dir() -> Path:
    """The Node package, installed; skips the calling test when node/npm are not on PATH."""
    for tool in ("node", "npm"):
        if shutil.which(tool) is None:
            pytest.skip(f"{tool} not found on PATH: the Foxglove checks (tests/foxglove) need it")
    if not (FOXGLOVE_DIR / "node_modules" / ".package-lock.json").is_file():
        res = subprocess.run(
            ["npm", "ci", "--no-audit", "--no-fund", "--loglevel=error"],
            cwd=FOXGLOVE_DIR,
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert res.returncode == 0, f"npm ci in {FOXGLOVE_DIR} failed: {res.stderr[-2000:]}"
    return FOXGLOVE_DIR


def mcap_check(path: str | Path, dump: tuple[str, ...] = ()) -> dict[str, Any]:
    """Foxglove's reading of an MCAP file (tests/foxglove/mcap-check.mjs), as a dict."""
    cmd = ["node", "mcap-check.mjs", str(path)]
    for topic in dump:
        cmd += ["--dump", topic]
    res = subprocess.run(cmd, cwd=foxglove_dir(), capture_output=True, text=True, timeout=120)
    assert res.stdout, f"mcap-check printed nothing (exit {res.returncode}): {res.stderr}"
    return json.loads(res.stdout)
