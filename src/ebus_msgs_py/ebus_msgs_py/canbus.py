"""A node's view of the CAN bus: what it transmits each cycle and what it has received.

Pure Python (no rclpy): the ECU nodes, the plant's BMS and the batch engine all use these two
classes, so the graph and the batch engine put the very same bytes on the bus.

`CanTransmitter` builds one bus cycle of a sender: the frames due in cycle ``n`` by their DBC
cycle time, E2E protected with per-frame alive counters, after scenario faults (drop, corrupt,
delay) that act on the wire like a faulty harness would. `CanReceiver` unpacks cycles, checks
every frame through its stream's E2E state machine (`ebus_msgs_py.e2e.E2EStream`: isolated
losses bridged and counted, sustained loss INVALID, recovery after a run of good frames) and
keeps the latest good values with the stream's status.

The per-frame work of both runs in the CAN layer's kernel (`ebus_msgs_py.can_kernel`: compiled,
or interpreted on lists, bit for bit the same): a transmitter's cycle is one call (its values
put into a value row), a receiver's message and poll one call each over one row holding every
stream's state (each `E2EStream` a view of its part). The wire faults' random draws stay here.
"""

from __future__ import annotations

import random
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ebus_msgs_py import can_kernel, rows
from ebus_msgs_py.can import (
    CAN_FRAME_SIZE,
    CanDecodeError,
    CanMatrix,
    FrameSpec,
    every_cycles,
    matrix,
    pack_can_frames,
    put_values,
    unpack_can_frames,
)
from ebus_msgs_py.can_codec import frame_due
from ebus_msgs_py.can_kernel import CAN_DATA_AT, next_counter, poll, receive, transmit
from ebus_msgs_py.constants import CYCLE_S
from ebus_msgs_py.e2e import (
    DEFAULT_E2E,
    ST_GOOD,
    ST_LAST_VERDICT,
    ST_STATE,
    STATUS_CODE,
    STATUSES,
    X_VALID,
    E2EChecker,
    E2EParams,
    E2EState,
    E2EStatus,
    E2EStream,
    stream_size,
)


@dataclass(frozen=True)
class FrameFault:
    """One wire fault on the frames of one sender (scenario ``faults`` entry).

    kind: ``frame_drop`` (lose the frame with ``probability``), ``frame_corrupt`` (flip one payload
    bit with ``probability``; the E2E CRC then fails), ``frame_delay`` (deliver ``delay_s`` late).
    ``frame`` is a frame name or ``all``. ``at_s`` is when the fault starts (default 0),
    ``duration_s`` how long it lasts (None: to the end; ``frame_drop`` of ``all`` with
    probability 1 for 0.1 s is a 100 ms bus outage).
    """

    kind: str
    frame: str = "all"
    probability: float = 1.0
    seed: int = 0
    delay_s: float = 0.0
    at_s: float = 0.0
    duration_s: float | None = None

    def applies_to(self, name: str) -> bool:
        return self.frame in ("all", name)

    def active(self, t_s: float) -> bool:
        """Whether the fault acts on a frame sent at ``t_s`` (half-open [at_s, at_s + d))."""
        if t_s < self.at_s:
            return False
        return self.duration_s is None or t_s < self.at_s + self.duration_s - 1e-9


def due(spec: FrameSpec, cycle: int) -> bool:
    """Whether a frame with the DBC cycle time is sent in bus cycle ``cycle`` (10 ms base)."""
    return cycle % every_cycles(spec) == 0


@dataclass
class CanTransmitter:
    """The transmit side of one DBC node (VCU, BCU, MCU or BMS). A cycle's frames are encoded by
    the CAN layer's kernel (`ebus_msgs_py.can_kernel.transmit`: range checks, packing, E2E,
    the wire format) when every frame of the node is coded; the wire faults are applied here."""

    sender: str
    faults: Sequence[FrameFault] = ()
    can: CanMatrix = field(default_factory=matrix)
    sent: int = 0
    dropped: int = 0
    corrupted: int = 0
    _delayed: list[tuple[int, int, bytes]] = field(default_factory=list)
    _rngs: dict[int, random.Random] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.frames = self.can.sent_by(self.sender)
        if not self.frames:
            raise ValueError(f"{self.sender!r} sends no frame in the DBC")
        names = {f.name for f in self.frames}
        for i, fault in enumerate(self.faults):
            if fault.frame != "all" and fault.frame not in names:
                raise ValueError(f"fault {fault.kind}: {self.sender} does not send {fault.frame!r}")
            # one stream of draws per fault and sender: "all" frames of every sender fail
            # independently, not in the same cycles (str seeds are deterministic)
            self._rngs[i] = random.Random(f"{fault.seed}:{self.sender}")
        # (spec, its frame index in the matrix's table, its value fill) per frame, DBC order
        can = self.can
        self._schedule = tuple((f, can.index[f.name], can.fill[f.name]) for f in self.frames)
        self.compiled = can_kernel.compiled()
        make = can_kernel.row
        self._kernel = all(fill is not None and f.length <= 8 for f, _, fill in self._schedule)
        self._tx = make(len(self.frames), self.compiled)
        self._tx[:] = [float(i) for _, i, _ in self._schedule]
        self._counters = make(len(self.frames), self.compiled)  # alive counters, by position
        self._vals = make(can.n_values, self.compiled)
        size = CAN_FRAME_SIZE * len(self.frames)
        self._out = np.zeros(size, np.uint8) if self.compiled else bytearray(size)

    @property
    def counters(self) -> dict[str, int]:
        """The alive counter each frame is sent with next, by frame name."""
        return {f.name: int(c) for f, c in zip(self.frames, self._counters, strict=True)}

    def due_frames(self, cycle: int) -> tuple[FrameSpec, ...]:
        return tuple(f for f in self.frames if due(f, cycle))

    def cycle(self, cycle: int, values: Mapping[str, Mapping[str, float]]) -> bytes:
        """The bytes of bus cycle ``cycle``: every due frame encoded from ``values[name]``.

        Raises CanEncodeError (naming the signal) on an out-of-range value: nothing is sent.
        """
        k = self._encode(cycle, values) if self._kernel else -1
        if k < 0:  # a node with a frame not coded, or a refused value: frame by frame
            return self._send(cycle, self._encode_each(cycle, values))
        if not self.faults and not self._delayed:
            self.sent += k
            return bytes(self._out[: k * CAN_FRAME_SIZE])
        out, encoded, j = self._out, [], 0
        for spec, f, _ in self._schedule:
            if frame_due(self.can.table, f, cycle):
                o = j * CAN_FRAME_SIZE + CAN_DATA_AT
                encoded.append((spec, bytes(out[o : o + spec.length])))
                j += 1
        return self._send(cycle, encoded)

    def _encode(self, cycle: int, values: Mapping[str, Mapping[str, float]]) -> int:
        """The kernel's `transmit` of cycle ``cycle`` into ``_out``: the frames' count, or -1
        when a value is missing or refused (nothing sent, no counter advanced)."""
        can, vals = self.can, self._vals
        try:
            for spec, f, fill in self._schedule:
                if frame_due(can.table, f, cycle) and not put_values(vals, fill, values[spec.name]):
                    return -1
        except KeyError:
            return -1
        if self.compiled:
            k = can_kernel.call(
                can_kernel.OP_TRANSMIT,
                can.table_array,
                self._tx,
                self._counters,
                vals,
                can_kernel.EMPTY_IN,
                self._out,
                cycle,
                0,
            )
        else:
            k = transmit(can.table, self._tx, self._counters, vals, cycle, self._out)
        return k if k >= 0 else -1

    def _encode_each(
        self, cycle: int, values: Mapping[str, Mapping[str, float]]
    ) -> list[tuple[FrameSpec, bytes]]:
        """Every due frame through `CanMatrix.encode` (it raises the error of a refused value
        before any counter advances)."""
        counters, encode = self._counters, self.can.encode
        encoded = [
            (j, spec, encode(spec.name, values[spec.name], int(counters[j])))
            for j, (spec, _, _) in enumerate(self._schedule)
            if due(spec, cycle)
        ]
        for j, _, _ in encoded:
            counters[j] = next_counter(counters[j])
        return [(spec, data) for _, spec, data in encoded]

    def _send(self, cycle: int, encoded: list[tuple[FrameSpec, bytes]]) -> bytes:
        """The cycle's frames after the wire faults, with the delayed frames now due."""
        out: list[tuple[int, bytes]] = []
        t_s = cycle * CYCLE_S
        for spec, data in encoded:
            if self.faults:
                data = self._apply_faults(spec, data, cycle, t_s)
                if data is None:
                    continue
            out.append((spec.frame_id, data))
        if self._delayed:  # delayed frames whose time has come
            ready = [d for d in self._delayed if d[0] <= cycle]
            self._delayed = [d for d in self._delayed if d[0] > cycle]
            out.extend((fid, data) for _, fid, data in ready)
        self.sent += len(out)
        return pack_can_frames(out)

    def _apply_faults(self, spec: FrameSpec, data: bytes, cycle: int, t_s: float) -> bytes | None:
        for i, fault in enumerate(self.faults):
            if not fault.applies_to(spec.name) or not fault.active(t_s):
                continue
            rng = self._rngs[i]
            if fault.kind == "frame_drop" and rng.random() < fault.probability:
                self.dropped += 1
                return None
            if fault.kind == "frame_corrupt" and rng.random() < fault.probability:
                b = bytearray(data)
                bit = rng.randrange(8, 8 * len(b))  # a payload bit, not the CRC byte
                b[bit // 8] ^= 1 << (bit % 8)
                self.corrupted += 1
                data = bytes(b)
            if fault.kind == "frame_delay" and fault.delay_s > 0:
                lag = max(1, round(fault.delay_s / CYCLE_S))
                self._delayed.append((cycle + lag, spec.frame_id, data))
                return None
        return data


class RxFrame:
    """Latest state of one received frame stream: the last good values and the E2E stream
    state (`ebus_msgs_py.e2e.E2EStream`). ``status`` is OK while the stream is VALID (the
    values may then be up to ``max_bad_run`` slots old: an isolated lost or corrupt frame is
    bridged), else why not (NO_DATA, TIMEOUT, BAD_CRC, REPEATED, SKIPPED).

    ``values``: the last values that passed E2E (None before), a dict replaced with every good
    frame; a receiver's kernel decodes into its value row, the dict is built from it when read
    after a new good frame. ``last_verdict``: of the last frame received."""

    def __init__(
        self,
        spec: FrameSpec,
        stream: E2EStream,
        values: dict[str, float] | None = None,
        last_verdict: E2EStatus = E2EStatus.NO_DATA,
    ) -> None:
        self.spec, self.stream = spec, stream
        self._values = values
        self._row: Any = None  # the receiver's value row, once its kernel decodes this frame
        self._good = 0.0  # the stream's good frames the dict is of
        self.last_verdict = last_verdict

    def attach(self, vals: Any, at: int, names: tuple[str, ...]) -> None:
        """Take the values from value row ``vals`` (``names``' values from ``at`` on)."""
        s = self.stream
        self._row, self._names, self._span = vals, names, slice(at, at + len(names))
        self._to_list = isinstance(vals, np.ndarray)
        self._good_row, self._good_at = s._s, s._at + ST_GOOD
        self._good = self._good_row[self._good_at]

    def __repr__(self) -> str:
        return f"RxFrame({self.spec.name}, {self.state.name}, values={self.values!r})"

    @property
    def values(self) -> dict[str, float] | None:
        if self._row is not None:
            good = self._good_row[self._good_at]
            if good != self._good:
                self._good = good
                got = self._row[self._span]
                self._values = dict(
                    zip(self._names, got.tolist() if self._to_list else got, strict=True)
                )
        return self._values

    @values.setter
    def values(self, values: dict[str, float] | None) -> None:
        self._values = values

    @property
    def last_verdict(self) -> E2EStatus:
        s = self.stream
        return STATUSES[int(s._s[s._at + ST_LAST_VERDICT])]

    @last_verdict.setter
    def last_verdict(self, verdict: E2EStatus) -> None:
        s = self.stream
        s._s[s._at + ST_LAST_VERDICT] = STATUS_CODE[verdict]

    @property
    def checker(self) -> E2EChecker:
        return self.stream.checker

    @property
    def status(self) -> E2EStatus:
        return self.stream.status

    @property
    def state(self) -> E2EState:
        return self.stream.state

    @property
    def valid(self) -> bool:
        s = self.stream
        return bool(s._s[s._at + ST_STATE] == X_VALID)

    @property
    def errors(self) -> int:
        """Corrupt or out-of-sequence frames, and slots without a frame, since the start."""
        return self.stream.errors + self.stream.lost


@dataclass
class CanReceiver:
    """The receive side of one DBC node: E2E-checked latest values of every frame it listens to,
    each behind its E2E state machine with ``e2e`` thresholds. Every stream's state is a part
    of one row, stepped by the CAN layer's kernel (`ebus_msgs_py.can_kernel.receive`, `poll`)."""

    receiver: str
    can: CanMatrix = field(default_factory=matrix)
    e2e: E2EParams = DEFAULT_E2E
    unknown: int = 0

    def __post_init__(self) -> None:
        can = self.can
        self.frames: dict[str, RxFrame] = {}
        for f in can.received_by(self.receiver):
            checker = can.checker(f.name, max_counter_gap=self.e2e.max_counter_gap)
            slot_ns = round(f.cycle_time_s * 1e9)
            self.frames[f.name] = RxFrame(f, E2EStream(checker, slot_ns, self.e2e))
        self._by_id = {rx.spec.frame_id: rx for rx in self.frames.values()}
        self.compiled = can_kernel.compiled()
        make, size = can_kernel.row, stream_size(self.e2e)
        self._s = make(size * len(self.frames), self.compiled)
        self._vals = make(can.n_values, self.compiled)
        entries = []
        for j, (name, rx) in enumerate(self.frames.items()):
            rx.stream.bind(self._s, j * size)
            entries.extend(rows.to_row(can_kernel.RxEntry(can.index[name], j * size)))
        self._rxt = make(len(entries), self.compiled)
        self._rxt[:] = entries
        self._kernel = all(can.fill[name] is not None for name in self.frames)
        if self._kernel:
            for name, rx in self.frames.items():
                rx.attach(self._vals, can.fill[name][0], can.signal_names[name])

    def senders(self) -> tuple[str, ...]:
        return tuple(sorted({rx.spec.sender for rx in self.frames.values()}))

    def receive(self, buf: bytes | bytearray | Iterable[int], now_ns: int) -> None:
        """Take one bus-cycle message (N * 16 bytes) received at ``now_ns``."""
        if not self._kernel:
            self._receive_each(buf, now_ns)
            return
        data = buf if type(buf) is bytes else bytes(buf)
        can = self.can
        if self.compiled:
            m = can_kernel.call(
                can_kernel.OP_RECEIVE,
                can.table_array,
                self._rxt,
                self._s,
                self._vals,
                np.frombuffer(data, np.uint8),
                can_kernel.EMPTY_OUT,
                0,
                int(now_ns),
            )
        else:
            m = receive(can.table, self._rxt, self._s, self._vals, data, now_ns)
        if m < 0:
            self.unknown += 1

    def _receive_each(self, buf: bytes | bytearray | Iterable[int], now_ns: int) -> None:
        """`receive` frame by frame through each stream's `E2EStream.frame` and
        `CanMatrix.decode` (a receiver of a frame the row code does not decode)."""
        try:
            frames = list(unpack_can_frames(buf))
        except CanDecodeError:
            self.unknown += 1
            return
        by_id, decode = self._by_id, self.can.decode
        for frame_id, data in frames:
            rx = by_id.get(frame_id)
            if rx is None:
                continue  # a frame this node does not listen to: normal on a shared bus
            verdict, decoded = rx.stream.frame(data, now_ns, lambda d, i=frame_id: decode(i, d))
            rx.last_verdict = verdict
            if decoded is not None:
                rx.values = decoded[1]

    def poll(self, now_ns: int) -> None:
        """Count the frame slots that passed without a frame up to ``now_ns`` (call once per
        cycle before reading)."""
        if self.compiled:
            can_kernel.call(
                can_kernel.OP_POLL,
                self.can.table_array,
                self._rxt,
                self._s,
                self._vals,
                can_kernel.EMPTY_IN,
                can_kernel.EMPTY_OUT,
                0,
                int(now_ns),
            )
        else:
            poll(self._rxt, self._s, now_ns)

    def __getitem__(self, name: str) -> RxFrame:
        return self.frames[name]
