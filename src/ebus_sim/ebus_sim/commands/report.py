"""`ebus report`: figures and a comparison table from recordings (`ebus_sim.analysis.report`)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``ebus report`` on an argparse subparsers object."""
    p = subparsers.add_parser(
        "report",
        help="figures and a comparison table from recordings",
        description="Plot each recording (speeds, slip, torques, pressures, motor and battery, "
        "energy, trajectory), compare them and write report.md with the metrics table. A "
        "truncated recording is reported from what is readable; the exit status is then 3.",
    )
    p.add_argument("files", nargs="+", type=Path, metavar="FILE.mcap")
    p.add_argument("--out", required=True, type=Path, metavar="DIR")
    p.set_defaults(func=run_report)
    return p


def run_report(args: argparse.Namespace) -> int:
    import sys

    from ebus_sim.analysis.report import write_report
    from ebus_sim.recording.layout import EXIT_TRUNCATED

    res = write_report(args.files, args.out)
    print(f"ebus report: {res.markdown} ({len(res.figures)} figures, {len(res.runs)} runs)")
    for where in res.truncated:  # reported from what was readable: say so, exit 3
        print(f"ebus report: warning: {where}", file=sys.stderr)
    return EXIT_TRUNCATED if res.truncated else 0
