"""Summaries of a recording by our reader and by an independent one (rosbags), to compare; a
decoded message as plain data, to compare field by field."""

from __future__ import annotations

import math
import os
from pathlib import Path
from types import SimpleNamespace
from typing import Any

from ebus_sim.recording.reader import iter_messages


def topic_summary(path: str | os.PathLike) -> dict[str, tuple[int, int, int]]:
    """{topic: (message count, first log time ns, last log time ns)} by ebus_sim's reader."""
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


def plain(value: Any) -> Any:
    """A decoded message as nested dicts and lists (NaN as a marker, so NaN equals NaN).
    mcap-ros2's message classes keep their fields in ``__slots__`` (``vars`` is empty)."""
    if isinstance(value, SimpleNamespace):
        return {"_type": type(value).__name__} | {
            k: plain(getattr(value, k)) for k in type(value).__slots__
        }
    if isinstance(value, bytes | bytearray):
        return list(value)
    if isinstance(value, list | tuple):
        return [plain(v) for v in value]
    if isinstance(value, float) and math.isnan(value):
        return "NaN"
    return value
