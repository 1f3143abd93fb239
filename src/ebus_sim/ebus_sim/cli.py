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

from ebus_msgs_py import kernels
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
    for command in sub.choices.values():
        show_defaults(command)
    return parser


def show_defaults(parser: argparse.ArgumentParser) -> None:
    """Append "(default: X)" to every option's help that has a default and does not say it
    already, so `ebus COMMAND --help` tells what an option left out means (argparse's own
    ArgumentDefaultsHelpFormatter also prints "default: None" and skips options without help)."""
    for action in parser._actions:  # argparse keeps its actions private; read-only use here
        default = action.default
        if not action.option_strings or action.help == argparse.SUPPRESS:
            continue
        if default in (None, False, argparse.SUPPRESS) or default == []:
            continue
        if "%(default)" in (action.help or "") or "default" in (action.help or ""):
            continue
        shown = " ".join(map(str, default)) if isinstance(default, (list, tuple)) else default
        action.help = f"{action.help} (default: {shown})" if action.help else f"default: {shown}"


def main(argv: list[str] | None = None) -> int:
    from ebus_sim.config.scenario import ScenarioError
    from ebus_sim.engines.graph import GraphError

    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        kernels.switch()  # a bad EBUS_COMPILED is refused before any work
        code = int(args.func(args) or 0)
        sys.stdout.flush()  # here, not at exit: a closed pipe is handled below
        return code
    except KeyboardInterrupt:
        print("ebus: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # the reader went away (`ebus topics | head`): stop quietly, as the shell's own tools do
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 128 + 13  # SIGPIPE
    except (UserError, ScenarioError, FileNotFoundError, ValueError, OSError) as exc:
        if os.environ.get("EBUS_DEBUG"):
            raise
        print(f"ebus {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except GraphError as exc:  # the graph could not run: a node process died, lockstep stalled
        if os.environ.get("EBUS_DEBUG"):
            raise
        print(f"ebus {args.command}: the graph failed: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
