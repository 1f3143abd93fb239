"""The UN R13 Annex 13 suite on the batch engine, every strategy (`ebus r13 --engine batch`).

- Each row is the JSON object `ebus r13 --json` writes: id (the paragraph), text, passed,
  value, limit, unit, runs.
- docs/R13.md's summary and detail blocks are made from these very rows: a claim in the docs
  and the computed result cannot drift apart (regenerate with `ebus r13 --strategy all
  --engine batch --json F` and `scripts/update_readme.py --r13 F`).
- Which rows fail is pinned per strategy (KNOWN_FAILURES): a new failure or a new pass must be
  looked at and documented. The ABS strategies (proposed, proposed_plus, friction_only) pass
  every requirement, laden and unladen (issue 14).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from ebus_sim.config.scenario import STRATEGIES
from ebus_sim.studies.r13.suite import (
    detail_markdown,
    evaluate_many,
    read_json,
    summary_markdown,
    write_json,
)

ROOT = Path(__file__).resolve().parents[2]

#: (paragraph, requirement text) of the rows each strategy fails on the bus plant as shipped.
KNOWN_FAILURES: dict[str, set[tuple[str, str]]] = {
    # issue 14: every ABS strategy passes every requirement (asserted below)
    "proposed": set(),
    "friction_only": set(),
    "proposed_plus": set(),
    "regen_only": {
        # its rear ABS is the motor's PID and its front the rule-based law without the axle
        # regulation (laws/axle.py): split mu still turns it. (4.1 passes since the
        # sensor check knows the open differential: docs/CONTROL.md.)
        (
            "5.3.7",
            "split adhesion: steering within 120 deg in 2 s and 240 deg in all, no tyre crosses the line",
        ),
        # since 2026-12-25: unladen on ice its front wheels lock 1.50 s after a false sensor
        # exclusion lit the lamp (docs/R13.md; not the valve rule: the same with the nearest state)
        ("5.3.1", "no lock, 40 km/h, low adhesion (ice)"),
    },
    "no_abs": {
        ("4.1", "warning signal on when energised, off after the self-check, before braking"),
        ("4.1", "warning signal stays off on an MCU loss (a regen fault: FaultMcu)"),
        (
            "5.1",
            "energy: after ABS braking for t on ice and 4 full applications at a stop, the 5th still gives the secondary braking",
        ),
        ("5.2", "adhesion utilisation epsilon >= 0.75, laden, wet asphalt"),
        ("5.3.1", "no lock, 40 km/h, high adhesion (dry)"),
        ("5.3.1", "no lock, 40 km/h, low adhesion (ice)"),
        ("5.3.1", "no lock, 0.8 v_max = 80 km/h, high adhesion (dry)"),
        ("5.3.1", "no lock, 0.8 v_max = 80 km/h, low adhesion (ice)"),
        ("5.3.2", "no lock at a high -> low adhesion step"),
        (
            "5.3.3",
            "low -> high adhesion: deceleration up to 0.75 g k_H within 1 s, course kept, no lock",
        ),
        ("5.3.4", "no lock on split adhesion"),
        (
            "5.3.7",
            "split adhesion: steering within 120 deg in 2 s and 240 deg in all, no tyre crosses the line",
        ),
        # since 2026-12-25: unladen on ice its front wheels lock 1.50 s after a false sensor
        # exclusion lit the lamp (docs/R13.md; not the valve rule: the same with the nearest state)
        ("5.3.1", "no lock, 40 km/h, low adhesion (ice)"),
    },
}


#: The ABS strategies: issue 14 has them pass every requirement, in the default suite. The
#: other two (regen_only, no_abs) are the slow suite's (their stops are the longest: locked
#: wheels on ice), and so is the check of the whole R13.md blocks.
ABS_STRATEGIES = ("proposed", "friction_only", "proposed_plus")

#: A fixture runs the suite for the ABS strategies (~60 stops on 2 cores, 3-5 min on this
#: machine). The timeout guards against hangs; it measures no speed.
pytestmark = pytest.mark.timeout(900)


@pytest.fixture(scope="module")
def rows():
    return evaluate_many(list(ABS_STRATEGIES), "batch", jobs=2, progress=False)


@pytest.fixture(scope="module")
def all_rows(rows):
    others = [s for s in STRATEGIES if s not in ABS_STRATEGIES]
    every = rows + evaluate_many(others, "batch", jobs=2, progress=False)
    return sorted(every, key=lambda r: STRATEGIES.index(r.strategy))  # `ebus r13`'s order


def _block(page: Path, name: str) -> str:
    text = page.read_text()
    start, end = f"<!-- {name}:start -->\n", f"<!-- {name}:end -->"
    return text.split(start, 1)[1].split(end, 1)[0]


def _columns(table: str, strategies: tuple[str, ...]) -> list[list[str]]:
    """The summary table's rows (para, requirement and the cells of ``strategies``)."""
    lines = [ln for ln in table.splitlines() if ln.startswith("|")]
    head = [c.strip() for c in lines[0].strip("|").split("|")]
    keep = [0, 1] + [head.index(f"`{s}`") for s in strategies]
    return [[[c.strip() for c in ln.strip("|").split("|")][i] for i in keep] for ln in lines]


def _sections(block: str) -> dict[str, str]:
    """docs/R13.md's block per strategy: {strategy: its section}."""
    parts = block.split("\n`")
    return {p.lstrip("`").split("`", 1)[0]: p.lstrip("`") for p in parts if p.strip()}


def test_every_row_has_the_json_fields_and_survives_the_round_trip(rows, tmp_path) -> None:
    path = tmp_path / "r13.json"
    write_json(rows, path)
    objs = json.loads(path.read_text())
    assert len(objs) == len(rows) and len(rows) % len(ABS_STRATEGIES) == 0
    for obj in objs:
        assert {"id", "text", "passed", "value", "limit", "unit", "runs"} <= set(obj)
        assert obj["id"][0].isdigit() and obj["runs"], obj
        assert isinstance(obj["passed"], bool)
    assert read_json(path) == rows


def test_values_and_verdicts_agree(rows) -> None:
    """A row judged on its value alone passes exactly when the value is on the right side of
    the limit (5.2, 5.3.5: at least; the lock rows: at most). The other rows (4.1, 5.1, 5.3.3,
    5.3.7) have several criteria, the value being one of them."""
    single = ("5.2", "5.3.1", "5.3.2", "5.3.4", "5.3.5")
    for r in rows:
        if r.value is None or r.limit is None or r.id not in single:
            continue
        at_least = r.id in ("5.2", "5.3.5")
        ok = r.value >= r.limit if at_least else r.value <= r.limit
        assert ok == r.passed, r


def test_every_abs_strategy_passes_every_requirement(rows) -> None:
    failed = [(r.strategy, r.id, r.text, r.detail) for r in rows if not r.passed]
    assert not failed, failed
    assert {r.strategy for r in rows} == set(ABS_STRATEGIES)


def test_readme_and_r13_page_show_these_rows(rows) -> None:
    """docs/R13.md's summary columns and its sections of the ABS strategies are these
    rows (the whole blocks: the slow test below)."""
    readme = _block(ROOT / "docs" / "R13.md", "r13-summary")
    assert _columns(readme, ABS_STRATEGIES) == _columns(summary_markdown(rows), ABS_STRATEGIES)
    page = _sections(_block(ROOT / "docs" / "R13.md", "r13"))
    for s, text in _sections(detail_markdown(rows)).items():
        assert page[s] == text, s


@pytest.mark.slow
def test_readme_and_r13_page_are_made_from_these_rows(all_rows) -> None:
    assert _block(ROOT / "docs" / "R13.md", "r13-summary") == summary_markdown(all_rows)
    assert _block(ROOT / "docs" / "R13.md", "r13") == detail_markdown(all_rows)


@pytest.mark.slow
def test_the_failures_are_the_known_ones(all_rows) -> None:
    failed = {s: set() for s in STRATEGIES}
    for r in all_rows:
        if not r.passed:
            failed[r.strategy].add((r.id, r.text))
    assert failed == {s: KNOWN_FAILURES.get(s, set()) for s in STRATEGIES}


def test_bad_arguments_are_refused_by_name(tmp_path) -> None:
    ebus = Path(sys.executable).with_name("ebus")
    for args, needle in (
        (["--jobs", "0"], "--jobs 0"),
        (["--json", str(tmp_path / "no" / "such" / "r13.json")], "--json"),
        (["--strategy", "fastest"], "fastest"),
    ):
        res = subprocess.run(
            [str(ebus), "r13", "--engine", "batch", *args], capture_output=True, text=True
        )
        assert res.returncode != 0 and needle in res.stderr, (args, res.stderr)
        assert "Traceback" not in res.stderr
