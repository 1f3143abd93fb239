"""The `ebus` command line: run, record, live, replay, report, r13, bench, sweep, robustness, tools.

Every user error (bad scenario, missing file, bad parameter) ends in one line on stderr naming
what is wrong and exit status 2; no traceback. Each command lives in its own module of
`ebus_sim.commands` (``add_parser(subparsers)`` and the function it runs); this module only
builds the parser from them and turns errors into that one line.
"""

from __future__ import annotations

import argparse
import os
import sys

from ebus_sim.commands import (
    bench,
    can_bridge,
    export_can,
    live,
    r13,
    record,
    replay,
    report,
    robustness,
    run,
    sweep,
    tools,
)

#: In the order `ebus --help` lists them.
COMMANDS = (
    tools,
    run,
    record,
    live,
    replay,
    report,
    r13,
    bench,
    sweep,
    robustness,
    can_bridge,
    export_can,
)


class UserError(Exception):
    """An error the user can fix; printed without traceback."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="ebus",
        description="ebus-abs: electric bus regenerative ABS on a ROS 2 node graph.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for mod in COMMANDS:
        mod.add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    from ebus_sim.config.scenario import ScenarioError

    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print("ebus: interrupted", file=sys.stderr)
        return 130
    except (UserError, ScenarioError, FileNotFoundError, ValueError, OSError) as exc:
        if os.environ.get("EBUS_DEBUG"):
            raise
        print(f"ebus {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
