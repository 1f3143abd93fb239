"""The topic table is the single source: types import, roles hold, docs and code agree."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from ebus_msgs_py import topics
from ebus_msgs_py.can import matrix
from ebus_msgs_py.topics import TOPIC_TABLE, markdown_table

ROOT = Path(__file__).resolve().parents[1]
ECUS = ("bcu", "mcu", "vcu")


@pytest.mark.parametrize("t", TOPIC_TABLE, ids=lambda t: t.name)
def test_every_topic_type_imports_and_has_a_qos(t):
    cls = t.msg_class
    assert cls.__name__ == t.type.split("/")[-1]
    cls()  # constructible
    assert t.qos_profile.depth > 0
    assert t.rate_hz > 0
    assert t.units


def test_ground_truth_has_no_ecu_subscriber():
    for t in TOPIC_TABLE:
        if t.kind == "plant":
            assert not set(t.subscribers) & set(ECUS), t.name


def test_every_can_sender_has_its_topic_and_receivers_subscribe():
    can = matrix()
    senders = {f.sender for f in can.frames.values()}
    for s in senders:
        t = topics.can_topic_of(s)
        assert t.kind == "can"
        for f in can.sent_by(s):
            for r in f.receivers:
                node = "plant" if r == "BMS" else r.lower()
                assert node in t.subscribers, (t.name, f.name, r)


def string_literals(path: Path):
    tree = ast.parse(path.read_text(), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, str):
            yield node.lineno, node.value


def test_no_topic_name_literal_outside_the_contract_package():
    names = {t.name for t in TOPIC_TABLE} | {t.relative for t in TOPIC_TABLE}
    names.discard("diagnostics")  # also an ordinary word; the absolute name is still checked
    offenders = []
    for path in (ROOT / "src").rglob("*.py"):
        if "ebus_msgs_py" in path.parts:
            continue
        for line, value in string_literals(path):
            if value in names:
                offenders.append(f"{path.relative_to(ROOT)}:{line}: {value!r}")
    assert not offenders, "topic names spelled outside ebus_msgs_py:\n" + "\n".join(offenders)


def test_readme_topic_table_is_generated_from_the_table():
    readme = (ROOT / "README.md").read_text()
    start = "<!-- topic-table:start -->\n"
    end = "<!-- topic-table:end -->"
    assert start in readme and end in readme, "README lacks the topic-table markers"
    section = readme.split(start, 1)[1].split(end, 1)[0]
    assert section == markdown_table(), "README topic table is stale: run `ebus topics --markdown`"
