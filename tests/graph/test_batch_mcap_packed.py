"""The batch engine's packed recording equals the message-object one, message by message.

`BatchRecording` packs each message's CDR from the values with structs prepared once;
`ReferenceBatchRecording` builds the nodes' message objects and serialises them with rclpy (the
recording as it was). Each scenario below (cut short; faults, several strategies) is run once
per recording through the batch engine, and the two files have the same schemas, channels and
metadata, and topic by topic the same messages: log and publish time, sequence number, and
decoded content, field by field, floats exact, by three readers: the repo's streaming reader
(mcap-ros2's decoder), mcap's indexed reader (through the summary, chunk and message indexes
this writer builds) and rosbags (an independent CDR decoder, the Jazzy typestore). The two files'
raw bytes are not compared (rclpy leaves alignment padding uninitialised); the packed bytes are,
to what rosbags' serialiser writes for their content. With small chunks, a cut packed
file reads, as any recording, up to its last complete chunk, and what it reads is whole cycles
equal to the reference's.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from test_batch_mcap_equals_graph import file_layout, plain

from ebus_msgs_py.topics import DIAGNOSTICS, TOPIC_TABLE
from ebus_sim.config.parameters import run_parameters_json
from ebus_sim.config.scenario import Scenario, load
from ebus_sim.engines.batch import run_batch
from ebus_sim.engines.runner import _metadata
from ebus_sim.recording.batch_recording import BatchRecording, ReferenceBatchRecording
from ebus_sim.recording.reader import read_messages

# (shipped scenario, strategy, seconds kept): a dying MCU (an ERROR announcement mid-run), CAN
# frames corrupted on the wire (E2E errors, WARN), a frozen wheel-speed sensor (the warning
# lamp) and split mu with the driver steering (every plant field moves)
CASES = [
    ("mcu_fault_wet_50_laden", "proposed", 2.0),
    ("can_corrupt_wet_50_laden", "friction_only", 1.2),
    ("r13_warning_sensor_wet_50_laden", "regen_only", 2.0),
    ("split_mu_50_laden_steer", "proposed_plus", 1.0),
]


def cut(name: str, seconds: float, directory: Path) -> tuple[Scenario, str]:
    """A shipped scenario cut to ``seconds`` (the scenario and its YAML text)."""
    _, text = load(name)
    doc = yaml.safe_load(text)
    doc["duration_s"] = seconds
    path = directory / f"{name}.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False), encoding="utf-8")
    return load(str(path))


@pytest.fixture(scope="module", params=CASES, ids=[c[0] for c in CASES])
def pair(request, tmp_path_factory) -> dict[str, Path]:
    name, strategy, seconds = request.param
    d = tmp_path_factory.mktemp(name)
    scenario, text = cut(name, seconds, d)
    metadata = _metadata(text, strategy, run_parameters_json(scenario, strategy, "lockstep"))
    files = {}
    for key, cls in (("packed", BatchRecording), ("reference", ReferenceBatchRecording)):
        files[key] = d / f"{key}.mcap"
        with cls(files[key], metadata) as recording:
            run_batch(scenario, strategy, recording=recording)
    return files


def fields(value: Any) -> Any:
    """A message decoded by mcap-ros2 or rosbags as nested dicts of its fields and lists
    (bytes and numpy arrays as lists, NaN as a marker): the two decoders' objects compare."""
    if dataclasses.is_dataclass(value):  # rosbags
        # its constants (and __msgtype__) are annotated "ClassVar[...]" as strings, which
        # dataclasses does not see as class variables: they are not fields of the message
        names = [
            f.name for f in dataclasses.fields(value) if not str(f.type).startswith("ClassVar")
        ]
    elif hasattr(type(value), "__slots__") and not isinstance(value, str | bytes):  # mcap-ros2
        names = list(type(value).__slots__)
    else:
        names = None
    if names is not None:
        return {k: fields(getattr(value, k)) for k in names}
    if isinstance(value, np.ndarray):
        return [fields(v) for v in value.tolist()]
    if isinstance(value, bytes | bytearray):
        return list(value)
    if isinstance(value, list | tuple):
        return [fields(v) for v in value]
    if isinstance(value, float) and math.isnan(value):
        return "NaN"
    return value


def by_rosbags(path: Path) -> dict[str, list[tuple[int, Any]]]:
    """rosbags' reader and CDR decoder (ROS 2 Jazzy typestore): (log time, fields) by topic."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    out: dict[str, list[tuple[int, Any]]] = {}
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        for conn, t_ns, raw in reader.messages():
            msg = fields(reader.deserialize(raw, conn.msgtype))
            out.setdefault(conn.topic, []).append((t_ns, msg))
    return out


def by_index(path: Path) -> dict[str, list[tuple[int, int, int, Any]]]:
    """mcap's indexed reader: messages in log-time order through the summary's indexes."""
    out: dict[str, list[tuple[int, int, int, Any]]] = {}
    with open(path, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        assert reader.get_summary() is not None
        for _, channel, message, decoded in reader.iter_decoded_messages():
            row = (message.log_time, message.publish_time, message.sequence, plain(decoded))
            out.setdefault(channel.topic, []).append(row)
    return out


def test_packed_recording_has_the_reference_layout_and_metadata(pair):
    assert file_layout(pair["packed"]) == file_layout(pair["reference"])


def test_packed_recording_decodes_to_the_reference_by_the_repos_reader(pair):
    p, p_rep = read_messages(pair["packed"])
    r, r_rep = read_messages(pair["reference"])
    assert p_rep.complete and r_rep.complete
    assert p_rep.counts == r_rep.counts
    assert set(p_rep.counts) == {t.name for t in TOPIC_TABLE}
    assert p_rep.counts[DIAGNOSTICS.name] >= 3  # cycle 0, each ECU
    for name in p_rep.counts:
        pm, rm = p[name], r[name]
        if name == DIAGNOSTICS.name:

            def key(m):
                return m.log_time_ns, m.decoded.status[0].name

            pm, rm = sorted(pm, key=key), sorted(rm, key=key)
        assert len(pm) == len(rm) > 0, name
        for i, (x, y) in enumerate(zip(rm, pm, strict=True)):
            where = f"{name} message {i}"
            assert (y.log_time_ns, y.publish_time_ns) == (x.log_time_ns, x.publish_time_ns), where
            assert plain(y.decoded) == plain(x.decoded), where
            if name != DIAGNOSTICS.name:
                assert y.sequence == x.sequence, where


def test_packed_recording_decodes_to_the_reference_through_the_index(pair):
    p, r = by_index(pair["packed"]), by_index(pair["reference"])
    assert p.keys() == r.keys() == {t.name for t in TOPIC_TABLE}
    for name in r:
        pm, rm = p[name], r[name]
        if name == DIAGNOSTICS.name:

            def key(row):
                return row[0], row[3]["status"][0]["name"]

            # sequence numbers of /diagnostics follow the write order within a cycle
            pm = [row[:2] + row[3:] for row in sorted(pm, key=key)]
            rm = [row[:2] + row[3:] for row in sorted(rm, key=key)]
        assert pm == rm, name


def test_packed_recording_decodes_to_the_reference_by_rosbags(pair):
    """rosbags decodes the packed file (every message: it refuses a CDR whose size does not
    match its type) to the reference's content as mcap-ros2 decodes it. (rosbags refuses many
    of the reference's own messages: rclpy's serialize_message leaves bytes past the end.)"""
    p = by_rosbags(pair["packed"])
    r, _ = read_messages(pair["reference"])
    assert p.keys() == r.keys() == {t.name for t in TOPIC_TABLE}
    for name in r:
        pm = p[name]
        rm = [(m.log_time_ns, fields(m.decoded)) for m in r[name]]
        if name == DIAGNOSTICS.name:

            def key(row):
                return row[0], row[1]["status"][0]["name"]

            pm, rm = sorted(pm, key=key), sorted(rm, key=key)
        assert pm == rm, name


def test_the_cases_record_what_they_are_chosen_for(pair):
    """Not a comparison of quiet runs: the faults show in the recording."""
    p, _ = read_messages(pair["packed"], [DIAGNOSTICS.name, "/io/valve_cmd", "/plant/odom"])
    assert {v for m in p["/io/valve_cmd"] for v in m.decoded.position} - {0.0}
    assert any(m.decoded.twist.twist.linear.x > 5.0 for m in p["/plant/odom"])
    name = pair["packed"].parent.name
    levels = {s.level for m in p[DIAGNOSTICS.name] for s in m.decoded.status}
    if name.startswith(("mcu_fault", "can_corrupt")):
        assert levels - {0}, levels  # a WARN or an ERROR announcement


SMALL_CHUNK = 8192  # bytes (uncompressed): a few cycles a chunk


@pytest.fixture(scope="module")
def small_chunks(tmp_path_factory) -> dict[str, Path]:
    """The first second of the wet stop recorded both ways with small chunks."""
    d = tmp_path_factory.mktemp("small_chunks")
    scenario, text = cut("wet_asphalt_50_laden", 1.0, d)
    metadata = _metadata(text, "proposed", run_parameters_json(scenario, "proposed", "lockstep"))
    files = {}
    for key, cls in (("packed", BatchRecording), ("reference", ReferenceBatchRecording)):
        files[key] = d / f"{key}.mcap"
        # chunks by size alone: a chunk open 1 s of wall time is written out too (the writer's
        # bound for a killed run), which a loaded machine reached in 1 CI run
        with cls(files[key], metadata, chunk_size=SMALL_CHUNK, max_chunk_age_s=None) as recording:
            run_batch(scenario, "proposed", recording=recording)
    return files


def chunk_indexes(path: Path) -> list[Any]:
    with open(path, "rb") as fh:
        chunks = make_reader(fh).get_summary().chunk_indexes
    return sorted(chunks, key=lambda c: c.chunk_start_offset)


def test_small_chunks_stay_small_and_hold_whole_cycles(small_chunks):
    """A chunk is written once it passes the chunk size, as before; the packed recording
    appends a cycle's messages at once, so its chunks end at a cycle's end."""
    for path in small_chunks.values():
        chunks = chunk_indexes(path)
        assert len(chunks) > 10
        assert all(c.uncompressed_size > SMALL_CHUNK for c in chunks[:-1])
    packed = chunk_indexes(small_chunks["packed"])
    # past the first (it holds the schema and channel records too): at most one cycle more
    # than the chunk size (a cycle's records are under half of SMALL_CHUNK)
    assert max(c.uncompressed_size for c in packed[1:]) < SMALL_CHUNK + SMALL_CHUNK // 2
    for a, b in itertools.pairwise(packed):  # no cycle is split across two chunks
        assert a.message_end_time < b.message_start_time


def test_a_cut_packed_file_reads_whole_cycles_equal_to_the_reference(small_chunks):
    """Cut inside chunk k, the packed file reads up to the end of chunk k-1 (the last complete
    chunk, as any recording of this writer), and what it reads is the reference's messages,
    topic by topic, in whole cycles."""
    path = small_chunks["packed"]
    data = path.read_bytes()
    chunks = chunk_indexes(path)
    ref, _ = read_messages(small_chunks["reference"])
    for k in (1, len(chunks) // 2, len(chunks) - 1):
        start = chunks[k].chunk_start_offset
        short = path.parent / f"cut{k}.mcap"
        short.write_bytes(data[: start + chunks[k].chunk_length // 2])
        msgs, rep = read_messages(short)
        assert rep.truncated and rep.error
        assert rep.good_bytes == start
        assert rep.last_log_time_ns == chunks[k - 1].message_end_time
        cycles = {name: len(ms) for name, ms in msgs.items() if name != DIAGNOSTICS.name}
        assert len(set(cycles.values())) == 1 and min(cycles.values()) > 0, cycles
        for name, ms in msgs.items():
            expected = ref[name][: len(ms)]
            assert [(m.log_time_ns, m.sequence, plain(m.decoded)) for m in ms] == [
                (m.log_time_ns, m.sequence, plain(m.decoded)) for m in expected
            ], name


def reserialised_by_rosbags(path: Path) -> tuple[int, dict[str, int]]:
    """How many messages the file holds, and by topic how many are not byte for byte what
    rosbags' CDR serialiser writes for the message rosbags decodes from them (or that rosbags
    cannot decode)."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    n, differ = 0, {}
    with AnyReader([path], default_typestore=store) as reader:
        for conn, _, raw in reader.messages():
            n += 1
            try:
                again = store.serialize_cdr(store.deserialize_cdr(raw, conn.msgtype), conn.msgtype)
            except Exception:
                again = None
            if again is None or bytes(again) != bytes(raw):
                differ[conn.topic] = differ.get(conn.topic, 0) + 1
    return n, differ


def test_packed_cdr_is_what_an_independent_serialiser_writes(pair):
    """Every packed message is, byte for byte, rosbags' CDR of its own content: the header,
    the alignment, zero padding, nothing after the last field. (rclpy's bytes, the reference
    file's, are not: uninitialised padding and bytes past the end.)"""
    n, differ = reserialised_by_rosbags(pair["packed"])
    assert n > 0 and differ == {}
    _, reference_differ = reserialised_by_rosbags(pair["reference"])
    assert reference_differ  # the comparison sees such differences
