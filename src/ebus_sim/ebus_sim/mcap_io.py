"""MCAP files with the ROS 2 profile: a writer for raw CDR messages and a tolerant reader.

What a file holds (DESIGN section 6, and what rosbag2's MCAP storage plugin writes, so Foxglove,
``ros2 bag play``, rosbags and mcap-ros2-support read it):

- profile ``ros2``; one schema per message type, named ``pkg/msg/Name``, encoding ``ros2msg``,
  whose text is the type's .msg file followed, for every type it depends on (transitively, once
  each), by a line of 80 ``=``, a line ``MSG: pkg/Name`` and that type's .msg text;
- one channel per topic, message encoding ``cdr``, channel metadata ``offered_qos_profiles``: the
  topic table's QoS as rosbag2's YAML list (defaults resolved the way a DDS endpoint reports them:
  infinite durations, automatic liveliness);
- messages as the raw CDR bytes a ROS 2 publisher sends; log time = publish time = simulated time
  in int nanoseconds (the caller supplies it);
- small chunks (64 KiB before compression, zstd), each written through to the file as soon as it
  is complete, so a recorder killed with SIGKILL loses at most the chunk in progress;
- a metadata record ``ebus`` with keys ``scenario`` (YAML text), ``strategy``, ``parameters``
  (JSON) and ``version``.

The reader reads the file front to back as a stream (no index needed), so a file without its
summary and footer (a recorder that was killed) reads up to its last complete record, and the
`ReadReport` says where it stopped and why.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import struct
import sys
import time
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from functools import cache
from importlib import metadata as importlib_metadata
from pathlib import Path
from typing import Any

from mcap.exceptions import InvalidMagic
from mcap.records import Channel, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer
from mcap_ros2.decoder import DecoderFactory
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
)

from ebus_msgs_py.topics import TOPICS

PROFILE = "ros2"
SCHEMA_ENCODING = "ros2msg"
MESSAGE_ENCODING = "cdr"
EBUS_METADATA = "ebus"
EBUS_METADATA_KEYS = ("scenario", "strategy", "parameters", "version")
DEFAULT_CHUNK_SIZE = 64 * 1024
DEFAULT_MAX_CHUNK_AGE_S = 1.0
DEFINITION_SEPARATOR = "=" * 80

_PRIMITIVES = frozenset(
    [
        "bool",
        "byte",
        "char",
        "float32",
        "float64",
        "int8",
        "uint8",
        "int16",
        "uint16",
        "int32",
        "uint32",
        "int64",
        "uint64",
        "string",
        "wstring",
    ]
)
# rmw's "infinite" duration as rosbag2 writes it in offered_qos_profiles.
_INFINITE_SEC, _INFINITE_NSEC = 9223372036, 854775807


class McapFileError(ValueError):
    """A file cannot be used: missing, not an MCAP, unreadable. The message names the file."""


def software_version() -> str:
    try:
        return importlib_metadata.version("ebus_sim")
    except importlib_metadata.PackageNotFoundError:
        return "0.0.0+unknown"


# --------------------------------------------------------------------------------------------
# Schemas: .msg text with dependencies


def _share_dirs() -> list[Path]:
    dirs = [Path(p) / "share" for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep)]
    dirs.append(Path(sys.prefix) / "share")
    return [d for d in dirs if str(d) != "share"]


def _msg_file(pkg: str, name: str) -> Path:
    for share in _share_dirs():
        path = share / pkg / "msg" / f"{name}.msg"
        if path.is_file():
            return path
    raise McapFileError(
        f"no .msg file for {pkg}/msg/{name} under {[str(d) for d in _share_dirs()]}"
    )


def _split_type(type_name: str) -> tuple[str, str]:
    """'pkg/msg/Name' or 'pkg/Name' -> (pkg, Name)."""
    parts = type_name.split("/")
    if len(parts) == 3 and parts[1] == "msg":
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise ValueError(f"not a ROS message type name: {type_name!r}")


def _dependencies(pkg: str, text: str) -> list[tuple[str, str]]:
    """Complex field types of a .msg text, in order of appearance, as (pkg, Name)."""
    out: list[tuple[str, str]] = []
    for raw in text.splitlines():
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        type_token = line.split()[0]  # constants ('int32 NAME=1') are primitive: skipped below
        base = re.sub(r"\[.*\]$", "", type_token)
        base = re.sub(r"<=\d+$", "", base)
        if base in _PRIMITIVES:
            continue
        if base == "Header":
            dep = ("std_msgs", "Header")
        elif "/" in base:
            dep = _split_type(base)
        else:
            dep = (pkg, base)
        if dep not in out:
            out.append(dep)
    return out


@cache
def message_definition(type_name: str) -> str:
    """The ros2msg schema text of ``type_name`` ('pkg/msg/Name') with all its dependencies."""
    pkg, name = _split_type(type_name)
    root = _msg_file(pkg, name).read_text(encoding="utf-8")
    parts = [root if root.endswith("\n") else root + "\n"]
    seen = {(pkg, name)}
    queue = _dependencies(pkg, root)
    while queue:
        dep = queue.pop(0)
        if dep in seen:
            continue
        seen.add(dep)
        text = _msg_file(*dep).read_text(encoding="utf-8")
        if not text.endswith("\n"):
            text += "\n"
        parts.append(f"{DEFINITION_SEPARATOR}\nMSG: {dep[0]}/{dep[1]}\n{text}")
        queue.extend(d for d in _dependencies(dep[0], text) if d not in seen)
    return "".join(parts)


def _duration_yaml(ns: int, indent: str) -> str:
    if ns <= 0:  # unspecified: DDS reports infinite
        sec, nsec = _INFINITE_SEC, _INFINITE_NSEC
    else:
        sec, nsec = divmod(ns, 1_000_000_000)
    return f"{indent}  sec: {sec}\n{indent}  nsec: {nsec}\n"


def qos_yaml(profiles: Iterable[QoSProfile]) -> str:
    """rosbag2's ``offered_qos_profiles`` YAML (Jazzy form: policy names as strings)."""
    out = []
    for q in profiles:
        liveliness = LivelinessPolicy(q.liveliness)
        if liveliness == LivelinessPolicy.SYSTEM_DEFAULT:
            liveliness = LivelinessPolicy.AUTOMATIC
        out.append(
            f"- history: {HistoryPolicy(q.history).name.lower()}\n"
            f"  depth: {q.depth}\n"
            f"  reliability: {ReliabilityPolicy(q.reliability).name.lower()}\n"
            f"  durability: {DurabilityPolicy(q.durability).name.lower()}\n"
            f"  deadline:\n{_duration_yaml(q.deadline.nanoseconds, '  ')}"
            f"  lifespan:\n{_duration_yaml(q.lifespan.nanoseconds, '  ')}"
            f"  liveliness: {liveliness.name.lower()}\n"
            f"  liveliness_lease_duration:\n"
            f"{_duration_yaml(q.liveliness_lease_duration.nanoseconds, '  ')}"
            f"  avoid_ros_namespace_conventions: {str(q.avoid_ros_namespace_conventions).lower()}\n"
        )
    return "".join(out)


# --------------------------------------------------------------------------------------------
# Writer


class _UnbufferedFile:
    """A file whose every write reaches the OS at once (no user-space buffer lost on SIGKILL).

    Not an io.RawIOBase on purpose: mcap's Writer would wrap that in a BufferedWriter.
    """

    def __init__(self, path: Path) -> None:
        self._fh = open(path, "wb", buffering=0)  # noqa: SIM115 (closed by close())

    def write(self, data: bytes) -> int:
        view = memoryview(data)
        while view:
            n = self._fh.write(view)
            view = view[n:]
        return len(data)

    def tell(self) -> int:
        return self._fh.tell()

    def flush(self) -> None:
        pass

    def close(self) -> None:
        self._fh.close()


class McapWriter:
    """Writes a ROS 2 MCAP file of raw CDR messages (see the module docstring for the layout).

    ``write(topic, data, log_time_ns)`` registers a topic of the topic table on first use; other
    topics need `add_topic` first. Use as a context manager or call `close`.
    ``max_chunk_age_s``: a chunk still open after this wall time is written out at the next
    message, so a slow live recording also reaches the disk steadily (None: size only).
    """

    def __init__(
        self,
        path: str | os.PathLike,
        *,
        chunk_size: int = DEFAULT_CHUNK_SIZE,
        compression: str = "zstd",
        max_chunk_age_s: float | None = DEFAULT_MAX_CHUNK_AGE_S,
    ) -> None:
        self.path = Path(path)
        try:
            comp = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4}[compression]
        except KeyError:
            raise ValueError(f"compression {compression!r}: use zstd or lz4") from None
        try:
            self._file = _UnbufferedFile(self.path)
        except OSError as exc:
            raise McapFileError(f"{self.path}: cannot write: {exc.strerror}") from None
        self._writer = Writer(self._file, chunk_size=chunk_size, compression=comp)
        self._writer.start(profile=PROFILE, library=f"ebus-abs/{software_version()}")
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._sequence: dict[str, int] = {}
        self._max_age = max_chunk_age_s
        self._pending = 0
        self._chunk_opened = time.monotonic()
        self._closed = False
        self.counts: dict[str, int] = {}
        self.first_log_time_ns: int | None = None
        self.last_log_time_ns: int | None = None

    # -- setup
    def add_topic(self, name: str, type_name: str, qos: QoSProfile | None = None) -> int:
        """Register a channel (idempotent); ``type_name`` as 'pkg/msg/Name'."""
        if name in self._channels:
            return self._channels[name]
        if type_name not in self._schemas:
            self._schemas[type_name] = self._writer.register_schema(
                name=type_name,
                encoding=SCHEMA_ENCODING,
                data=message_definition(type_name).encode("utf-8"),
            )
        meta = {"offered_qos_profiles": qos_yaml([qos])} if qos is not None else {}
        self._channels[name] = self._writer.register_channel(
            topic=name,
            message_encoding=MESSAGE_ENCODING,
            schema_id=self._schemas[type_name],
            metadata=meta,
        )
        self.counts.setdefault(name, 0)
        self._sequence.setdefault(name, 0)
        return self._channels[name]

    def add_table_topics(self, topics: Iterable[Any]) -> None:
        """Register topics of the topic table (ebus_msgs_py.topics.Topic rows)."""
        for t in topics:
            self.add_topic(t.name, t.type, t.qos_profile)

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        self._writer.add_metadata(name, {str(k): str(v) for k, v in data.items()})

    def add_ebus_metadata(
        self,
        scenario: str = "",
        strategy: str = "",
        parameters: Mapping[str, Any] | str | None = None,
        version: str | None = None,
    ) -> None:
        """The DESIGN ``ebus`` record: scenario YAML text, strategy, parameters JSON, version."""
        if parameters is None:
            params = "{}"
        elif isinstance(parameters, str):
            params = parameters
        else:
            params = json.dumps(parameters, sort_keys=True, default=_json_default)
        self.add_metadata(
            EBUS_METADATA,
            {
                "scenario": scenario,
                "strategy": strategy,
                "parameters": params,
                "version": version or software_version(),
            },
        )

    # -- data
    def write(
        self,
        topic: str,
        data: bytes,
        log_time_ns: int,
        publish_time_ns: int | None = None,
    ) -> None:
        """Append one message: raw CDR bytes (as a raw=True subscription delivers them)."""
        channel = self._channels.get(topic)
        if channel is None:
            row = TOPICS.get(topic)
            if row is None:
                raise KeyError(f"{topic!r} is neither in the topic table nor added with add_topic")
            channel = self.add_topic(row.name, row.type, row.qos_profile)
        log_time_ns = int(log_time_ns)
        seq = self._sequence[topic] = self._sequence[topic] + 1
        self._writer.add_message(
            channel_id=channel,
            log_time=log_time_ns,
            data=bytes(data),
            publish_time=log_time_ns if publish_time_ns is None else int(publish_time_ns),
            sequence=seq & 0xFFFFFFFF,
        )
        self.counts[topic] += 1
        if self.first_log_time_ns is None:
            self.first_log_time_ns = log_time_ns
        self.last_log_time_ns = log_time_ns
        self._pending += 1
        if self._max_age is not None:
            now = time.monotonic()
            if now - self._chunk_opened > self._max_age:
                self.flush()

    def write_message(self, topic: str, msg: Any, log_time_ns: int) -> None:
        """Serialise a ROS message object (rclpy) and append it."""
        from rclpy.serialization import serialize_message

        self.write(topic, serialize_message(msg), log_time_ns)

    def flush(self) -> None:
        """Write the chunk in progress to the file now."""
        if self._pending:
            self._writer.flush()
            self._pending = 0
        self._chunk_opened = time.monotonic()

    def close(self) -> None:
        """Write the last chunk, the summary and the footer; idempotent."""
        if self._closed:
            return
        self._closed = True
        try:
            self._writer.finish()
        finally:
            self._file.close()

    @property
    def closed(self) -> bool:
        return self._closed

    def __enter__(self) -> McapWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _json_default(obj: Any) -> Any:
    if hasattr(obj, "tolist"):
        return obj.tolist()
    if hasattr(obj, "__dataclass_fields__"):
        from dataclasses import asdict

        return asdict(obj)
    return str(obj)


# --------------------------------------------------------------------------------------------
# Reader


@dataclass
class RecordedMessage:
    """One message read back; ``decoded`` is the mcap-ros2 object (attributes like the msg)."""

    topic: str
    type_name: str
    log_time_ns: int
    publish_time_ns: int
    sequence: int
    data: bytes
    decoded: Any = None


@dataclass
class ReadReport:
    """What a read got: counts, metadata, and where and why it stopped if the file is cut."""

    path: str
    file_size: int = 0
    counts: dict[str, int] = field(default_factory=dict)
    types: dict[str, str] = field(default_factory=dict)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    complete: bool = False  # reached the footer
    good_bytes: int = 0  # end of the last complete record read
    error: str | None = None
    first_log_time_ns: int | None = None
    last_log_time_ns: int | None = None

    @property
    def messages(self) -> int:
        return sum(self.counts.values())

    @property
    def truncated(self) -> bool:
        return not self.complete

    def describe(self) -> str:
        """One line for users: complete, or where the readable part ends."""
        if self.complete:
            return f"{self.path}: complete, {self.messages} messages on {len(self.counts)} topics"
        t = (
            f", last log time {self.last_log_time_ns / 1e9:.3f} s"
            if self.last_log_time_ns is not None
            else ""
        )
        return (
            f"{self.path}: truncated or damaged at byte {self.good_bytes} of {self.file_size} "
            f"({self.error or 'no footer'}); read {self.messages} messages up to the last "
            f"complete chunk{t}"
        )


class _TellingFile:
    """Binary reader that knows the offset of what it handed out (for `ReadReport.good_bytes`)."""

    def __init__(self, fh: Any) -> None:
        self._fh = fh

    def read(self, n: int = -1) -> bytes:
        return self._fh.read(n)

    def tell(self) -> int:
        return self._fh.tell()


def _open_checked(path: Path) -> Any:
    if not path.exists():
        raise McapFileError(f"{path}: no such file")
    if path.is_dir():
        raise McapFileError(f"{path}: is a directory, not an MCAP file")
    try:
        fh = open(path, "rb")  # noqa: SIM115 (closed by the caller)
    except OSError as exc:
        raise McapFileError(f"{path}: cannot read: {exc.strerror}") from None
    head = fh.read(8)
    if head != b"\x89MCAP0\r\n":
        fh.close()
        raise McapFileError(f"{path}: not an MCAP file (bad magic bytes {head[:8]!r})")
    fh.seek(0)
    return fh


def iter_messages(
    path: str | os.PathLike,
    topics: Iterable[str] | None = None,
    *,
    decode: bool = True,
    report: ReadReport | None = None,
) -> Iterator[RecordedMessage]:
    """Yield the messages of ``path`` in file order, decoded with mcap-ros2 if ``decode``.

    Never raises for a cut or damaged data section: it stops at the last complete record and
    fills ``report`` (error, good_bytes, complete). Raises `McapFileError` for a missing file or
    one that is not an MCAP at all.
    """
    path = Path(path)
    rep = report if report is not None else ReadReport(str(path))
    rep.path = str(path)
    wanted = set(topics) if topics is not None else None
    fh = _open_checked(path)
    rep.file_size = os.fstat(fh.fileno()).st_size
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    decoders: dict[int, Any] = {}
    factory = DecoderFactory()
    try:
        records = StreamReader(_TellingFile(fh), record_size_limit=rep.file_size + 64).records
        while True:
            try:
                record = next(records)
            except StopIteration:
                break
            except InvalidMagic:
                rep.error = "bad magic at the end of the file"
                break
            except Exception as exc:  # a cut or corrupt record: report and stop
                rep.error = _describe_error(exc, fh.tell(), rep.file_size)
                break
            rep.good_bytes = fh.tell()
            if isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                channels[record.id] = record
                schema = schemas.get(record.schema_id)
                rep.types[record.topic] = schema.name if schema else ""
                if wanted is None or record.topic in wanted:
                    rep.counts.setdefault(record.topic, 0)
            elif isinstance(record, Metadata):
                rep.metadata[record.name] = dict(record.metadata)
            elif isinstance(record, Footer):
                rep.complete = True
            elif isinstance(record, Message):
                channel = channels.get(record.channel_id)
                if channel is None:
                    rep.error = f"message on unknown channel id {record.channel_id}"
                    break
                if wanted is not None and channel.topic not in wanted:
                    continue
                decoded = None
                if decode:
                    decoded = _decoder(channel, schemas, decoders, factory, path)(record.data)
                rep.counts[channel.topic] = rep.counts.get(channel.topic, 0) + 1
                if rep.first_log_time_ns is None:
                    rep.first_log_time_ns = record.log_time
                rep.last_log_time_ns = record.log_time
                yield RecordedMessage(
                    topic=channel.topic,
                    type_name=rep.types.get(channel.topic, ""),
                    log_time_ns=record.log_time,
                    publish_time_ns=record.publish_time,
                    sequence=record.sequence,
                    data=record.data,
                    decoded=decoded,
                )
    finally:
        fh.close()


def _describe_error(exc: Exception, offset: int, size: int) -> str:
    if offset >= size:
        return "file ends inside a record (recording interrupted)"
    text = str(exc) or type(exc).__name__
    return f"unreadable record ({type(exc).__name__}: {text[:120]})"


def _decoder(
    channel: Channel,
    schemas: Mapping[int, Schema],
    cache_: dict[int, Any],
    factory: DecoderFactory,
    path: Path,
) -> Any:
    dec = cache_.get(channel.id)
    if dec is None:
        schema = schemas.get(channel.schema_id)
        dec = factory.decoder_for(channel.message_encoding, schema) if schema else None
        if dec is None:
            raise McapFileError(
                f"{path}: topic {channel.topic}: cannot decode encoding "
                f"{channel.message_encoding!r} / schema {schema.encoding if schema else None!r}"
            )
        cache_[channel.id] = dec
    return dec


def read_messages(
    path: str | os.PathLike,
    topics: Iterable[str] | None = None,
    *,
    decode: bool = True,
) -> tuple[dict[str, list[RecordedMessage]], ReadReport]:
    """All messages per topic (file order) and the `ReadReport`."""
    rep = ReadReport(str(path))
    by_topic: dict[str, list[RecordedMessage]] = {}
    for m in iter_messages(path, topics, decode=decode, report=rep):
        by_topic.setdefault(m.topic, []).append(m)
    for name in rep.counts:
        by_topic.setdefault(name, [])
    return by_topic, rep


def read_report(path: str | os.PathLike) -> ReadReport:
    """Scan a file without decoding: counts, times, metadata, completeness."""
    rep = ReadReport(str(path))
    for _ in iter_messages(path, decode=False, report=rep):
        pass
    return rep


def ebus_metadata(report_or_path: ReadReport | str | os.PathLike) -> dict[str, Any]:
    """The ``ebus`` record with ``parameters`` parsed from JSON ({} if the record is absent)."""
    rep = report_or_path if isinstance(report_or_path, ReadReport) else read_report(report_or_path)
    rec = dict(rep.metadata.get(EBUS_METADATA, {}))
    if "parameters" in rec:
        with contextlib.suppress(json.JSONDecodeError):  # else leave the text as it is
            rec["parameters"] = json.loads(rec["parameters"] or "{}")
    return rec


def header_stamp_ns(data: bytes) -> int:
    """Time at the start of a CDR message whose first field is a Header or a Time.

    CDR: 4 bytes encapsulation (0x0001 little endian, 0x0000 big endian), then the stamp as
    int32 sec, uint32 nanosec.
    """
    endian = "<" if data[1] == 1 else ">"
    sec, nsec = struct.unpack_from(endian + "iI", data, 4)
    return sec * 1_000_000_000 + nsec


def topic_summary(path: str | os.PathLike) -> dict[str, tuple[int, int, int]]:
    """{topic: (message count, first log time ns, last log time ns)} by this module's reader."""
    first: dict[str, int] = {}
    last: dict[str, int] = {}
    counts: dict[str, int] = {}
    for m in iter_messages(path, decode=False):
        first.setdefault(m.topic, m.log_time_ns)
        last[m.topic] = m.log_time_ns
        counts[m.topic] = counts.get(m.topic, 0) + 1
    return {t: (counts[t], first[t], last[t]) for t in counts}


def rosbags_topic_summary(path: str | os.PathLike) -> dict[str, tuple[int, int, int]]:
    """The same summary by an independent reader: rosbags' AnyReader with the ROS 2 Jazzy
    typestore, deserialising every message (so a schema or CDR problem raises)."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    times: dict[str, list[int]] = {}
    with AnyReader([Path(path)], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        for conn, t_ns, raw in reader.messages():
            reader.deserialize(raw, conn.msgtype)
            times.setdefault(conn.topic, []).append(t_ns)
    return {t: (len(v), v[0], v[-1]) for t, v in times.items()}
