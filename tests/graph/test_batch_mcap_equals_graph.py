"""`ebus run --engine batch --out F.mcap` writes the recording the lockstep graph writes (issue 12).

One short run (the shipped 50 km/h wet stop cut to 3 s: 301 cycles, ABS cycling from 0.5 s on,
four /diagnostics per ECU) through both engines, each recorded. The two files have the same
schemas, channels and ``ebus`` metadata, and topic by topic the same messages: count, log and
publish time, and decoded content (mcap-ros2, from the files' own schemas) field by field,
floats exact. Raw CDR bytes are not compared (rclpy leaves alignment padding uninitialised).
/diagnostics is compared sorted by node: the three ECUs' messages of one cycle share a log time
and reach the graph's recorder in any order. The batch recording read back (`series_from_mcap`,
`ebus report`) gives the batch run's in-memory metrics. And the batch engine refuses what it
cannot honour instead of ignoring it.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import pytest
import yaml
from mcap.reader import make_reader

from ebus_msgs_py.topics import DIAGNOSTICS, TOPIC_TABLE
from ebus_sim.analysis.metrics import compute_metrics
from ebus_sim.analysis.series import series_from_mcap
from ebus_sim.cli import main
from ebus_sim.config.scenario import load
from ebus_sim.engines.runner import run_scenario
from ebus_sim.recording.reader import read_messages
from helpers.mcap_oracle import plain

CUT_S = 3.0
CYCLES = round(CUT_S / 0.01) + 1  # cycles 0..300: the run ends at duration_s
DIAG_PER_ECU = 4  # cycles 0, 100, 200, 300


@pytest.fixture(scope="module")
def scenario_file(tmp_path_factory) -> Path:
    _, text = load("wet_asphalt_50_laden")
    doc = yaml.safe_load(text)
    doc["duration_s"] = CUT_S
    doc["name"] = "wet_asphalt_50_laden_first_3s"
    path = tmp_path_factory.mktemp("scenario") / f"{doc['name']}.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False), encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def runs(scenario_file, tmp_path_factory, domain_id) -> dict[str, Any]:
    d = tmp_path_factory.mktemp("recordings")
    ref = str(scenario_file)
    return {
        "graph": run_scenario(ref, "proposed", d / "graph.mcap", domain_id=domain_id),
        "batch": run_scenario(ref, "proposed", d / "batch.mcap", engine="batch"),
    }


def file_layout(path: Path) -> tuple[Any, ...]:
    """Schemas, channels (with their QoS metadata), metadata records and profile of a file."""
    with open(path, "rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        header = reader.get_header()
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    schemas = sorted((s.name, s.encoding, s.data) for s in summary.schemas.values())
    channels = sorted(
        (c.topic, c.message_encoding, summary.schemas[c.schema_id].name, dict(c.metadata))
        for c in summary.channels.values()
    )
    return header.profile, schemas, channels, metadata


def test_batch_recording_has_the_graph_recordings_layout_and_metadata(runs):
    g, b = runs["graph"].mcap, runs["batch"].mcap
    assert b is not None and b.is_file()
    profile, schemas, channels, metadata = file_layout(b)
    assert (profile, schemas, channels, metadata) == file_layout(g)
    assert profile == "ros2"
    assert {c[0] for c in channels} == {t.name for t in TOPIC_TABLE}
    assert {s[1] for s in schemas} == {"ros2msg"} and {c[1] for c in channels} == {"cdr"}
    ebus = metadata["ebus"]
    assert set(ebus) == {"scenario", "strategy", "parameters", "version"}
    assert ebus["strategy"] == "proposed" and "duration_s: 3.0" in ebus["scenario"]
    assert json.loads(ebus["parameters"])["plant"]["duration_s"] == CUT_S


def test_batch_recording_decodes_to_the_graph_recording(runs):
    g, g_rep = read_messages(runs["graph"].mcap)
    b, b_rep = read_messages(runs["batch"].mcap)
    assert g_rep.complete and b_rep.complete
    expected = {t.name: CYCLES for t in TOPIC_TABLE} | {DIAGNOSTICS.name: 3 * DIAG_PER_ECU}
    assert g_rep.counts == expected
    assert b_rep.counts == expected
    for row in TOPIC_TABLE:
        gm, bm = g[row.name], b[row.name]
        if row is DIAGNOSTICS:

            def key(m):
                return m.log_time_ns, m.decoded.status[0].name

            gm, bm = sorted(gm, key=key), sorted(bm, key=key)
        for i, (x, y) in enumerate(zip(gm, bm, strict=True)):
            where = f"{row.name} message {i}"
            assert (y.log_time_ns, y.publish_time_ns) == (x.log_time_ns, x.publish_time_ns), where
            assert plain(y.decoded) == plain(x.decoded), where
            if row is not DIAGNOSTICS:
                assert y.sequence == x.sequence, where
    # simulated time: cycle n at n * 10 ms, on every topic
    assert [m.log_time_ns for m in b["/can/bcu_tx"]] == [n * 10_000_000 for n in range(CYCLES)]
    # not a comparison of empty messages: ABS cycles the valves, the BCU sends frames
    assert {v for m in b["/io/valve_cmd"] for v in m.decoded.position} == {-1.0, 0.0, 1.0}
    assert all(len(m.decoded.data) > 0 for m in b["/can/bcu_tx"])
    odom = plain(b["/plant/odom"][100].decoded)
    assert odom["twist"]["twist"]["linear"]["x"] > 5.0 and odom["header"]["frame_id"] == "road"


def _same(a: Any, b: Any) -> bool:
    """Metrics equal key by key, floats exact, NaN equal to NaN."""
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return type(a) is type(b) and a == b


def test_batch_recording_read_back_gives_the_batch_runs_metrics(runs, tmp_path):
    b = runs["batch"]
    assert b.metrics["abs_active_s"] > 0.0 and b.metrics["bcu_abs_active_s"] > 0.0
    assert _same(compute_metrics(series_from_mcap(b.mcap)), b.metrics)
    out = tmp_path / "report"
    assert main(["report", str(b.mcap), "--out", str(out)]) == 0
    reported = json.loads((out / "metrics.json").read_text())[b.mcap.stem]
    assert reported == json.loads(json.dumps(b.metrics))


@pytest.mark.parametrize(
    ("options", "named"),
    [
        (["--mode", "realtime"], "--mode realtime"),
        (["--processes"], "--processes"),
        (["--progress"], "--progress"),
    ],
)
def test_batch_engine_refuses_what_it_cannot_honour(
    options, named, scenario_file, tmp_path, capsys
):
    out = tmp_path / "run.mcap"
    argv = ["run", str(scenario_file), "--engine", "batch", "--out", str(out), *options]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert named in err and "batch engine" in err and "--engine graph" in err
    assert not out.exists()
