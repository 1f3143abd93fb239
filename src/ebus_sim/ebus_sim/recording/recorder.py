"""The MCAP recorder: a node that writes every topic of the table (or a subset) to a file.

In process, the graph runner adds a `Recorder` to its executor next to the ECU nodes; from the
shell, ``ebus record --out F.mcap [--topics ...]`` records a live graph started elsewhere until
SIGINT or SIGTERM and then closes the file properly.

Log time of each message: its header stamp (simulated time) when its type starts with a Header
or a Time (every /io, /plant, /clock and /diagnostics type). CAN topics carry no stamp: with
``lockstep=True`` the k-th message on a CAN topic is its sender's cycle k (lockstep.py) and is
logged at k * CYCLE_NS exactly (the recorder must be running before the first cycle); otherwise
at the runner's ``time_source()`` if given, else the latest /clock (up to a cycle late: topics
are not ordered with each other). What arrives before the first /clock (realtime ECUs start
sending before the plant's first step) is held and written at that first clock time, so a
recording never mixes the simulated and the wall time base (in Foxglove one would stretch the
timeline over 56 years); if no /clock comes within `CLOCK_WAIT_S` (a bus without a simulator,
such as a bridged bench), the held and all later unstamped messages are logged at their receive
wall time.
Zero loss: reliable subscriptions with the table's QoS and a history of at least
`MIN_DEPTH` messages per topic, and on stop the executor is drained before the file is closed.
"""

from __future__ import annotations

import struct
import time
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any

from rclpy.node import Node
from rclpy.qos import QoSProfile

from ebus_msgs_py import topics as T
from ebus_sim.recording.layout import McapWriteError
from ebus_sim.recording.writer import McapWriter

MIN_DEPTH = 1000  # per-topic history of a recording subscription
_STAMPED_FIRST_FIELDS = ("std_msgs/Header", "builtin_interfaces/Time")


#: How long unstamped messages wait for a first /clock before the wall time base is used [s].
CLOCK_WAIT_S = 1.0


def deep_table_qos(row: T.Topic, min_depth: int) -> QoSProfile:
    """The table's QoS for ``row`` with a history of at least ``min_depth`` messages."""
    q = row.qos_profile
    return QoSProfile(
        history=q.history,
        depth=max(q.depth, min_depth),
        reliability=q.reliability,
        durability=q.durability,
    )


def recording_qos(row: T.Topic) -> QoSProfile:
    """The table's QoS for ``row`` with a history deep enough not to drop while writing."""
    return deep_table_qos(row, MIN_DEPTH)


def is_stamped(row: T.Topic) -> bool:
    """True if the type's first field is a Header or a Time (readable from the CDR bytes)."""
    first = next(iter(row.msg_class.get_fields_and_field_types().values()))
    return first in _STAMPED_FIRST_FIELDS


def resolve_topics(names: Iterable[str | T.Topic] | None) -> tuple[T.Topic, ...]:
    """Table rows for ``names`` (absolute or relative names, or rows); all rows for None."""
    if names is None:
        return T.TOPIC_TABLE
    rows = []
    for n in names:
        if isinstance(n, T.Topic):
            rows.append(n)
            continue
        name = n if n.startswith("/") else "/" + n
        if name not in T.TOPICS:
            known = ", ".join(t.name for t in T.TOPIC_TABLE)
            raise ValueError(f"unknown topic {n!r}; the topic table has: {known}")
        rows.append(T.TOPICS[name])
    return tuple(dict.fromkeys(rows))


def header_stamp_ns(data: bytes) -> int:
    """Time at the start of a CDR message whose first field is a Header or a Time.

    CDR: 4 bytes encapsulation (0x0001 little endian, 0x0000 big endian), then the stamp as
    int32 sec, uint32 nanosec.
    """
    endian = "<" if data[1] == 1 else ">"
    sec, nsec = struct.unpack_from(endian + "iI", data, 4)
    return sec * 1_000_000_000 + nsec


class Recorder(Node):
    """Subscribes raw (CDR bytes) to ``topics`` and writes every message to an MCAP file.

    ``out``: a path (the recorder owns the file and writes the ``ebus`` metadata record from
    ``metadata``: keys scenario, strategy, parameters, version) or an open `McapWriter`
    (the caller owns it and its metadata). ``time_source()``: simulated time in ns for messages
    without a stamp (the in-process runner passes its clock). Call `close` (or destroy_node)
    when done; ``counts`` holds the messages written per topic.
    """

    def __init__(
        self,
        out: str | Path | McapWriter,
        topics: Iterable[str | T.Topic] | None = None,
        *,
        metadata: Mapping[str, Any] | None = None,
        time_source: Callable[[], int] | None = None,
        lockstep: bool = False,
        node_name: str = "ebus_recorder",
        **node_kwargs: Any,
    ) -> None:
        super().__init__(node_name, **node_kwargs)
        self.rows = resolve_topics(topics)
        if isinstance(out, McapWriter):
            self.writer, self._owns_writer = out, False
        else:
            self.writer, self._owns_writer = McapWriter(out), True
            self.writer.add_ebus_metadata(**dict(metadata or {}))
        self._time_source = time_source
        self._lockstep = lockstep
        self.error: McapWriteError | None = None  # a failed write stopped the recording
        self.stopped_at_total = 0
        self._clock_ns: int | None = None
        self._held: list[tuple[str, bytes, int]] = []  # unstamped, before the first /clock
        self._wall_time_base = False
        self.writer.add_table_topics(self.rows)
        self._subs = []
        for row in self.rows:
            self._subs.append(
                self.create_subscription(
                    row.msg_class,
                    row.relative,
                    self._callback(row),
                    recording_qos(row),
                    raw=True,
                )
            )
        # held messages reach the file within CLOCK_WAIT_S even when nothing else arrives
        self._hold_timer = self.create_timer(CLOCK_WAIT_S / 4, self._check_held)
        if T.CLOCK not in self.rows:  # still follow sim time for unstamped topics
            self._subs.append(
                self.create_subscription(
                    T.CLOCK.msg_class,
                    T.CLOCK.relative,
                    self._on_clock,
                    T.CLOCK.qos_profile,
                    raw=True,
                )
            )

    def _on_clock(self, data: bytes) -> None:
        self._clock_ns = header_stamp_ns(data)
        self._write_held(self._clock_ns)

    def _write(self, name: str, data: bytes, t_ns: int) -> None:
        """Write one message; a failed write (disk full, file-size limit) stops the recording:
        `error` says why and the owner ends the run (the file keeps its complete chunks)."""
        if self.error is not None:
            return
        try:
            self.writer.write(name, data, t_ns)
        except McapWriteError as exc:
            self.error = exc
            self.stopped_at_total = sum(self.writer.counts.values())

    def _callback(self, row: T.Topic) -> Callable[[bytes], None]:
        write = self._write
        name = row.name
        if row == T.CLOCK:

            def on_clock(data: bytes) -> None:
                self._clock_ns = t = header_stamp_ns(data)
                write(name, data, t)
                self._write_held(t)

            return on_clock
        if is_stamped(row):
            return lambda data: write(name, data, header_stamp_ns(data))
        if self._lockstep and row.kind == "can":
            cycle = [0]

            def on_can_cycle(data: bytes) -> None:
                write(name, data, cycle[0] * T.CYCLE_NS)
                cycle[0] += 1

            return on_can_cycle

        def on_unstamped(data: bytes) -> None:
            if self._time_source is not None:
                write(name, data, int(self._time_source()))
            elif self._clock_ns is not None:
                write(name, data, self._clock_ns)
            else:
                self._hold(name, data)

        return on_unstamped

    def _hold(self, name: str, data: bytes) -> None:
        """An unstamped message before any /clock: hold it, or log it at wall time once
        `CLOCK_WAIT_S` passed without a clock (see the module docstring)."""
        if self._wall_time_base:
            self._write(name, data, time.time_ns())
            return
        self._held.append((name, data, time.time_ns()))
        self._check_held()

    def _check_held(self) -> None:
        """Give up waiting for a clock once the oldest held message is `CLOCK_WAIT_S` old."""
        if self._held and time.time_ns() - self._held[0][2] > CLOCK_WAIT_S * 1e9:
            self._write_held(None)
            self._wall_time_base = True

    def _write_held(self, t_ns: int | None) -> None:
        """Write the held messages at ``t_ns`` (None: each at its receive wall time)."""
        held, self._held = self._held, []
        for name, data, wall in held:
            self._write(name, data, wall if t_ns is None else t_ns)

    @property
    def counts(self) -> dict[str, int]:
        return dict(self.writer.counts)

    @property
    def total(self) -> int:
        """Messages received: written, or held for a first /clock."""
        return sum(self.writer.counts.values()) + len(self._held)

    def close(self) -> None:
        """Stop writing and finish the file (summary, footer) if the recorder owns it."""
        for sub in self._subs:
            self.destroy_subscription(sub)
        self._subs = []
        self._write_held(None)  # never a clock: they keep their receive times
        if self._owns_writer:
            self.writer.close()

    def destroy_node(self) -> None:
        self.close()
        super().destroy_node()


def drain(executor: Any, recorder: Recorder, quiet_s: float = 0.3, max_s: float = 10.0) -> None:
    """Spin until no message arrived for ``quiet_s`` (what DDS holds is written before close)."""
    deadline = time.monotonic() + max_s
    last, quiet_since = recorder.total, time.monotonic()
    while time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
        if recorder.total != last:
            last, quiet_since = recorder.total, time.monotonic()
        elif time.monotonic() - quiet_since >= quiet_s:
            return
