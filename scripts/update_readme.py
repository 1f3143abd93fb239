#!/usr/bin/env python3
"""Regenerate the generated sections of README.md: the topic table (always), and optionally
the results and bench sections from files written by `ebus` (--results F.md, --bench F.txt)."""

from __future__ import annotations

import argparse
from pathlib import Path

from ebus_msgs_py.topics import markdown_table

ROOT = Path(__file__).resolve().parents[1]


def replace_section(text: str, name: str, body: str) -> str:
    start, end = f"<!-- {name}:start -->\n", f"<!-- {name}:end -->"
    if start not in text or end not in text:
        raise SystemExit(f"README.md has no {name} markers")
    head, rest = text.split(start, 1)
    _, tail = rest.split(end, 1)
    return head + start + body + end + tail


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--results", type=Path, help="Markdown to put in the results section")
    ap.add_argument("--bench", type=Path, help="text to put in the bench section")
    args = ap.parse_args()
    readme = ROOT / "README.md"
    text = replace_section(readme.read_text(), "topic-table", markdown_table())
    if args.results:
        text = replace_section(text, "results", args.results.read_text())
    if args.bench:
        text = replace_section(text, "bench", "```\n" + args.bench.read_text() + "```\n")
    readme.write_text(text)


if __name__ == "__main__":
    main()
