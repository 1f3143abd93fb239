"""A node's view of the CAN bus: what it transmits each cycle and what it has received.

Pure Python (no rclpy): the ECU nodes, the plant's BMS and the batch engine all use these two
classes, so the graph and the batch engine put the very same bytes on the bus.

`CanTransmitter` builds one bus cycle of a sender: the frames due in cycle ``n`` by their DBC
cycle time, E2E protected with per-frame alive counters, after scenario faults (drop, corrupt,
delay) that act on the wire like a faulty harness would. `CanReceiver` unpacks cycles, checks
every frame through its stream's E2E state machine (`ebus_msgs_py.e2e.E2EStream`: isolated
losses bridged and counted, sustained loss INVALID, recovery after a run of good frames) and
keeps the latest good values with the stream's status.
"""

from __future__ import annotations

import random
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field

from ebus_msgs_py.can import (
    CanDecodeError,
    CanMatrix,
    FrameSpec,
    matrix,
    pack_can_frames,
    unpack_can_frames,
)
from ebus_msgs_py.constants import CYCLE_S
from ebus_msgs_py.e2e import DEFAULT_E2E, E2EChecker, E2EParams, E2EState, E2EStatus, E2EStream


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
    every = max(1, round(spec.cycle_time_s / CYCLE_S))
    return cycle % every == 0


@dataclass
class CanTransmitter:
    """The transmit side of one DBC node (VCU, BCU, MCU or BMS)."""

    sender: str
    faults: Sequence[FrameFault] = ()
    can: CanMatrix = field(default_factory=matrix)
    counters: dict[str, int] = field(default_factory=dict)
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
        # (spec, every how many cycles it is due) per frame: `due`, computed once
        self._schedule = tuple((f, max(1, round(f.cycle_time_s / CYCLE_S))) for f in self.frames)

    def due_frames(self, cycle: int) -> tuple[FrameSpec, ...]:
        return tuple(f for f in self.frames if due(f, cycle))

    def cycle(self, cycle: int, values: Mapping[str, Mapping[str, float]]) -> bytes:
        """The bytes of bus cycle ``cycle``: every due frame encoded from ``values[name]``.

        Raises CanEncodeError (naming the signal) on an out-of-range value: nothing is sent.
        """
        counters = self.counters
        encode = self.can.encode
        encoded = [
            (spec, encode(spec.name, values[spec.name], counters.get(spec.name, 0)))
            for spec, every in self._schedule
            if cycle % every == 0
        ]
        out: list[tuple[int, bytes]] = []
        t_s = cycle * CYCLE_S
        for spec, data in encoded:
            counters[spec.name] = (counters.get(spec.name, 0) + 1) % 16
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


@dataclass
class RxFrame:
    """Latest state of one received frame stream: the last good values and the E2E stream
    state (`ebus_msgs_py.e2e.E2EStream`). ``status`` is OK while the stream is VALID (the
    values may then be up to ``max_bad_run`` slots old: an isolated lost or corrupt frame is
    bridged), else why not (NO_DATA, TIMEOUT, BAD_CRC, REPEATED, SKIPPED)."""

    spec: FrameSpec
    stream: E2EStream
    values: dict[str, float] | None = None  # last values that passed E2E
    last_verdict: E2EStatus = E2EStatus.NO_DATA  # of the last frame received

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
        return self.stream.state is E2EState.VALID

    @property
    def errors(self) -> int:
        """Corrupt or out-of-sequence frames, and slots without a frame, since the start."""
        return self.stream.errors + self.stream.lost


@dataclass
class CanReceiver:
    """The receive side of one DBC node: E2E-checked latest values of every frame it listens to,
    each behind its E2E state machine with ``e2e`` thresholds."""

    receiver: str
    can: CanMatrix = field(default_factory=matrix)
    e2e: E2EParams = DEFAULT_E2E
    unknown: int = 0

    def __post_init__(self) -> None:
        self.frames: dict[str, RxFrame] = {}
        for f in self.can.received_by(self.receiver):
            checker = self.can.checker(f.name, max_counter_gap=self.e2e.max_counter_gap)
            slot_ns = round(f.cycle_time_s * 1e9)
            self.frames[f.name] = RxFrame(f, E2EStream(checker, slot_ns, self.e2e))
        self._by_id = {rx.spec.frame_id: rx for rx in self.frames.values()}

    def senders(self) -> tuple[str, ...]:
        return tuple(sorted({rx.spec.sender for rx in self.frames.values()}))

    def receive(self, buf: bytes | bytearray | Iterable[int], now_ns: int) -> None:
        """Take one bus-cycle message (N * 16 bytes) received at ``now_ns``."""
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
        for rx in self.frames.values():
            rx.stream.poll(now_ns)

    def __getitem__(self, name: str) -> RxFrame:
        return self.frames[name]
