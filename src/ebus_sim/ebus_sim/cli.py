"""The `ebus` command line: run, record, replay, report, r13, bench, sweep and tools.

Every user error (bad scenario, missing file, bad parameter) ends in one line on stderr naming
what is wrong and exit status 2; no traceback.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

# Subcommands implemented in their own modules, each exposing add_parser(subparsers).
_MODULE_COMMANDS = (
    "ebus_sim.run_cmd",
    "ebus_sim.recorder",
    "ebus_sim.replay",
    "ebus_sim.report",
    "ebus_sim.r13",
    "ebus_sim.bench",
    "ebus_sim.sweep",
    "ebus_sim.can_bridge",
    "ebus_sim.export_can",
)


class UserError(Exception):
    """An error the user can fix; printed without traceback."""


def _cmd_scenarios(args: argparse.Namespace) -> int:
    from ebus_sim.scenario import load, shipped_scenarios

    for name in shipped_scenarios():
        sc, _ = load(name)
        print(f"{name:36s} {sc.description}")
    return 0


def _cmd_topics(args: argparse.Namespace) -> int:
    from ebus_msgs_py.topics import TOPIC_TABLE, markdown_table

    if args.markdown:
        sys.stdout.write(markdown_table())
    else:
        for t in TOPIC_TABLE:
            print(f"{t.name:22s} {t.type:36s} {t.publisher:6s} -> {', '.join(t.subscribers)}")
    return 0


def _cmd_dbc(args: argparse.Namespace) -> int:
    from ebus_msgs_py.can import dbc_path

    print(dbc_path())
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="ebus",
        description="ebus-abs: electric bus regenerative ABS on a ROS 2 node graph.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    p = sub.add_parser("scenarios", help="list the shipped scenarios")
    p.set_defaults(func=_cmd_scenarios)
    p = sub.add_parser("topics", help="print the topic table")
    p.add_argument("--markdown", action="store_true", help="as the README's Markdown table")
    p.set_defaults(func=_cmd_topics)
    p = sub.add_parser("dbc", help="print the path of the CAN matrix (DBC) for CAN tools")
    p.set_defaults(func=_cmd_dbc)
    for mod_name in _MODULE_COMMANDS:
        try:
            mod = importlib.import_module(mod_name)
        except ModuleNotFoundError as exc:
            if exc.name == mod_name:
                continue  # command not built yet
            raise
        mod.add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    from ebus_sim.scenario import ScenarioError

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
