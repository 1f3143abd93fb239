"""`ebus export-can`: a recorded run's CAN traffic as ASC, BLF or candump .log."""

from __future__ import annotations

import argparse
import sys

from ebus_sim.recording import export_can as exporter


def _cmd(args: argparse.Namespace) -> int:
    from ebus_sim.recording.layout import EXIT_TRUNCATED

    report = exporter.export_can(args.mcap, args.out, args.topics)
    prefix = "ebus export-can: warning: " if report.truncated else ""
    print(prefix + report.source, file=sys.stderr)
    print(report.describe())
    return EXIT_TRUNCATED if report.truncated else 0


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``ebus export-can``."""
    p = subparsers.add_parser(
        "export-can",
        help="write the CAN traffic of a recorded run as ASC, BLF or candump .log",
        description=exporter.__doc__.split("\n\n")[1],
    )
    p.add_argument("mcap", help="recorded run (.mcap)")
    p.add_argument("--out", required=True, help="output file: .asc, .blf or .log")
    p.add_argument("--topics", nargs="+", default=None, help="only these CAN topics")
    p.set_defaults(func=_cmd)
    return p
