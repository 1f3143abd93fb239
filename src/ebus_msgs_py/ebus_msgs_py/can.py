"""The CAN matrix: frames of ebus.dbc, strict E2E-protected codecs, and the ROS wire format.

On the ROS wire a frame is its Linux SocketCAN ``struct can_frame``: 16 bytes, little-endian u32
CAN ID (bit 31 set for extended IDs), u8 data length, 3 pad bytes, 8 data bytes. Several frames
travel in one std_msgs/UInt8MultiArray by concatenation (``data`` is N * 16 bytes); see
``topics.py`` for why each sender has its own topic.
"""

from __future__ import annotations

import math
import operator
import struct
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass
from functools import cache
from importlib import resources
from typing import Any

import cantools
import cantools.database
import numpy as np

from ebus_msgs_py import can_kernel
from ebus_msgs_py.can_codec import (
    FT_CODED,
    FT_LENGTH,
    FT_SIZE,
    FT_VALUES_AT,
    FrameCodec,
    compile_frame,
    decode_frame,
    encode_frame,
    table,
)
from ebus_msgs_py.can_kernel import CAN_EFF_FLAG, CAN_EFF_MASK, CAN_FRAME_SIZE
from ebus_msgs_py.constants import CYCLE_S
from ebus_msgs_py.e2e import COUNTER_MODULO, E2EChecker, protect

DBC_FILE = "ebus.dbc"
_CAN_FRAME = struct.Struct("<IB3x8s")
E2E_SIGNALS = ("CRC", "AliveCounter")


#: Highest nominal (arbitration) bit rate of a CAN bus, bit/s: ISO 11898-1 classical CAN. A CAN FD
#: data phase is faster; python-can takes it apart (``data_bitrate``).
MAX_BITRATE_BIT_S = 1_000_000
#: Lowest bit rate accepted, bit/s (assumed: the lowest in common adapters' rate tables, e.g.
#: PCAN-Basic's PCAN_BAUD_5K).
MIN_BITRATE_BIT_S = 5_000


def check_bitrate(bitrate: int | None) -> None:
    """Raise ValueError naming the option when ``bitrate`` (bit/s, None: the interface's own)
    is not a CAN bit rate."""
    if bitrate is not None and not MIN_BITRATE_BIT_S <= bitrate <= MAX_BITRATE_BIT_S:
        raise ValueError(
            f"--bitrate {bitrate}: not a CAN bit rate; give {MIN_BITRATE_BIT_S} to "
            f"{MAX_BITRATE_BIT_S} bit/s (e.g. 500000)"
        )


class CanEncodeError(ValueError):
    """A value cannot be sent: names the frame, the signal, the value and the bound."""


class CanDecodeError(ValueError):
    """Received bytes are not a frame of the matrix (unknown ID, wrong length)."""


def dbc_path() -> str:
    """Filesystem path of the packaged DBC (for users' CAN tools)."""
    return str(resources.files("ebus_msgs_py").joinpath(DBC_FILE))


@cache
def load_database() -> cantools.database.can.Database:
    """The DBC as a plain cantools database."""
    return cantools.database.load_file(dbc_path(), strict=True)


@dataclass(frozen=True)
class SignalSpec:
    """One signal's physical range and scaling, as the DBC states it."""

    name: str
    minimum: float
    maximum: float
    scale: float
    offset: float
    unit: str

    def saturate(self, value: float, floor: bool = False) -> float:
        """``value`` clipped into the signal's range, as a sensor or ECU that reports a
        measurement saturated at its signal's range does; ``floor`` first rounds it DOWN to the
        signal's resolution (a limit is never reported higher than it is: the DBC's encoding
        would round to nearest)."""
        if floor:
            value = math.floor(value / self.scale + 1e-9) * self.scale
        return min(max(value, self.minimum), self.maximum)


@dataclass(frozen=True)
class FrameSpec:
    """One frame of the matrix."""

    name: str
    frame_id: int
    sender: str
    receivers: tuple[str, ...]
    cycle_time_s: float
    data_id: int
    length: int
    signals: Mapping[str, SignalSpec]

    @property
    def is_extended(self) -> bool:
        return self.frame_id > 0x7FF

    def timeout_s(self, missed_cycles: int = 3) -> float:
        """Receiver timeout: ``missed_cycles`` cycles without a frame (docs/INTERFACES.md, CAN matrix and E2E)."""
        return missed_cycles * self.cycle_time_s


class CanMatrix:
    """Strict codec for every frame of the DBC, with E2E protection."""

    def __init__(self, db: cantools.database.can.Database | None = None) -> None:
        self.db = db if db is not None else load_database()
        frames = {}
        for msg in self.db.messages:
            receivers = sorted({r for s in msg.signals for r in s.receivers})
            attrs = msg.dbc.attributes if msg.dbc else {}
            signals = {
                s.name: SignalSpec(
                    s.name,
                    float(s.minimum),
                    float(s.maximum),
                    float(s.scale),
                    float(s.offset),
                    s.unit or "",
                )
                for s in msg.signals
            }
            frames[msg.name] = FrameSpec(
                name=msg.name,
                frame_id=msg.frame_id,
                sender=msg.senders[0],
                receivers=tuple(receivers),
                cycle_time_s=msg.cycle_time / 1000.0,
                data_id=int(attrs["E2EDataID"].value),
                length=msg.length,
                signals=signals,
            )
        self.frames: dict[str, FrameSpec] = frames
        self._by_id = {f.frame_id: f for f in frames.values()}
        self._messages = {m.name: m for m in self.db.messages}
        # the precompiled bit operations of each frame (None: cantools encodes it); the
        # application signals to check in encode, in DBC order, with their bounds
        self._codecs: dict[str, FrameCodec | None] = {
            m.name: compile_frame(m) for m in self.db.messages
        }
        self._app_signals = {
            name: tuple(
                (n, s.minimum, s.maximum, s.unit)
                for n, s in spec.signals.items()
                if n not in E2E_SIGNALS
            )
            for name, spec in frames.items()
        }
        # the kernel's table of the DBC (`can_codec.table`): frame f is the f-th message
        self.index = {m.name: f for f, m in enumerate(self.db.messages)}
        self.table = table(
            [
                (
                    frames[m.name].frame_id,
                    frames[m.name].data_id,
                    every_cycles(frames[m.name]),
                    self._codecs[m.name],
                    [(n, s.minimum, s.maximum) for n, s in frames[m.name].signals.items()],
                )
                for m in self.db.messages
            ]
        )
        self.table_array = np.array(self.table)
        self.n_values = sum(len(f.signals) for f in frames.values())
        self.signal_names = {name: tuple(spec.signals) for name, spec in frames.items()}
        # per frame: (its values' offset in a value row, the positions of its application
        # signals there, a getter of their values from a dict, their count, and the offset of
        # the first when they are one after the other, else -1), for coded frames
        self.fill: dict[str, tuple[int, tuple[int, ...], Any, int, int] | None] = {}
        for name, f in self.index.items():
            fa = f * FT_SIZE
            if not self.table[fa + FT_CODED]:
                self.fill[name] = None
                continue
            names = self.signal_names[name]
            app = tuple(i for i, n in enumerate(names) if n not in E2E_SIGNALS)
            get = operator.itemgetter(*(names[i] for i in app))
            if len(app) < 2:  # a tuple of values from the getter all the same
                get = (lambda d, k=names[app[0]]: (d[k],)) if app else (lambda d: ())
            va = int(self.table[fa + FT_VALUES_AT])
            run = bool(app) and app == tuple(range(app[0], app[0] + len(app)))
            self.fill[name] = (va, app, get, len(app), va + app[0] if run else -1)

    def frame(self, name: str) -> FrameSpec:
        try:
            return self.frames[name]
        except KeyError:
            raise KeyError(f"unknown CAN frame {name!r}; known: {sorted(self.frames)}") from None

    def by_id(self, frame_id: int) -> FrameSpec:
        try:
            return self._by_id[frame_id]
        except KeyError:
            raise CanDecodeError(f"unknown CAN ID 0x{frame_id:X}") from None

    def sent_by(self, node: str) -> tuple[FrameSpec, ...]:
        return tuple(f for f in self.frames.values() if f.sender == node)

    def received_by(self, node: str) -> tuple[FrameSpec, ...]:
        return tuple(f for f in self.frames.values() if node in f.receivers)

    def encode(self, name: str, values: Mapping[str, float], counter: int) -> bytes:
        """Encode the application signals of frame ``name`` and E2E-protect it.

        ``values`` holds every signal but CRC and AliveCounter, in physical units. Out-of-range,
        NaN or infinite values raise `CanEncodeError` naming frame, signal, value and bound; the
        value is quantised by the DBC scaling (what a real receiver would see). The bytes are
        those of `encode_reference` (cantools), packed by the row code of the frame's table
        (`can_codec.encode_frame`; compiled when kernels run compiled); a value it refuses
        goes through `encode_reference`, which raises the error naming it.
        """
        self.frame(name)
        fill = self.fill[name]
        if fill is not None:
            use = can_kernel.compiled()
            vals = can_kernel.row(self.n_values, use)
            if put_values(vals, fill, values):
                f = self.index[name]
                length = int(self.table[f * FT_SIZE + FT_LENGTH])
                if use:
                    out = np.zeros(length, np.uint8)
                    err = can_kernel.call(
                        can_kernel.OP_ENCODE,
                        self.table_array,
                        can_kernel.EMPTY_ROW,
                        can_kernel.EMPTY_ROW,
                        vals,
                        can_kernel.EMPTY_IN,
                        out,
                        f,
                        int(counter),
                    )
                else:
                    out = bytearray(length)
                    err = encode_frame(self.table, f, vals, counter, out, 0)
                if err == 0:
                    return bytes(out)
        # not coded, or a value the row code refuses: cantools, and the errors named
        return self.encode_reference(name, values, counter)

    def encode_reference(self, name: str, values: Mapping[str, float], counter: int) -> bytes:
        """`encode` through cantools alone: the reference the precompiled codec must equal."""
        spec = self.frame(name)
        data = self._cantools_encode(name, self._checked(name, values, counter))
        protect(spec.data_id, data, counter)
        return bytes(data)

    def _checked(self, name: str, values: Mapping[str, float], counter: int) -> dict:
        """Every signal's value for the packer, after the strict checks (errors name them)."""
        full: dict[str, float | int] = {"CRC": 0, "AliveCounter": counter % COUNTER_MODULO}
        isfinite = math.isfinite
        for sig_name, lo, hi, unit in self._app_signals[name]:
            try:
                v = values[sig_name]
            except KeyError:
                raise CanEncodeError(f"{name}.{sig_name}: missing value") from None
            fv = float(v)
            if not isfinite(fv):
                raise CanEncodeError(f"{name}.{sig_name}: value {v!r} is not finite")
            if fv < lo or fv > hi:
                raise CanEncodeError(
                    f"{name}.{sig_name}: value {fv:g} {unit} outside [{lo:g}, {hi:g}]"
                )
            full[sig_name] = fv
        if len(values) != len(full) - 2:
            extra = set(values) - set(self.frames[name].signals)
            if extra:
                raise CanEncodeError(f"{name}: unknown signal(s) {sorted(extra)}")
        return full

    def _cantools_encode(self, name: str, full: Mapping[str, float | int]) -> bytearray:
        try:
            # The range and finiteness checks of `_checked` are cantools' strict checks (and
            # name the bound); repeating them inside cantools would triple the cost of a frame.
            return bytearray(self._messages[name].encode(full, scaling=True, strict=False))
        except (cantools.database.EncodeError, OverflowError, ValueError) as exc:
            raise CanEncodeError(f"{name}: {exc}") from exc

    def decode(self, frame_id: int, data: bytes) -> tuple[FrameSpec, dict[str, float]]:
        """Decode a frame's payload into physical values (CRC and AliveCounter included)."""
        spec = self.by_id(frame_id)
        if len(data) != spec.length:
            raise CanDecodeError(
                f"{spec.name}: payload is {len(data)} bytes, the DBC says {spec.length}"
            )
        fill = self.fill[spec.name]
        if fill is None:
            return self.decode_reference(frame_id, data)
        f, names = self.index[spec.name], self.signal_names[spec.name]
        va = fill[0]
        if can_kernel.compiled():
            vals = np.zeros(self.n_values)
            buf = np.frombuffer(bytes(data), np.uint8)
            can_kernel.call(
                can_kernel.OP_DECODE,
                self.table_array,
                can_kernel.EMPTY_ROW,
                can_kernel.EMPTY_ROW,
                vals,
                buf,
                can_kernel.EMPTY_OUT,
                f,
                0,
            )
            got = vals[va : va + len(names)].tolist()
        else:
            got = [0.0] * self.n_values
            decode_frame(self.table, f, data, 0, got)
            got = got[va : va + len(names)]
        return spec, dict(zip(names, got, strict=True))

    def decode_reference(self, frame_id: int, data: bytes) -> tuple[FrameSpec, dict[str, float]]:
        """`decode` through cantools alone: the reference the precompiled codec must equal."""
        spec = self.by_id(frame_id)
        if len(data) != spec.length:
            raise CanDecodeError(
                f"{spec.name}: payload is {len(data)} bytes, the DBC says {spec.length}"
            )
        values = self._messages[spec.name].decode(
            data, decode_choices=False, scaling=True, allow_truncated=False
        )
        return spec, {k: float(v) for k, v in values.items()}

    def checker(self, name: str, missed_cycles: int = 3, max_counter_gap: int = 1) -> E2EChecker:
        """A receiver-side E2E checker for frame ``name`` with the receiver timeout of three missed cycles."""
        spec = self.frame(name)
        return E2EChecker(
            data_id=spec.data_id,
            timeout_ns=round(spec.timeout_s(missed_cycles) * 1e9),
            max_counter_gap=max_counter_gap,
        )


def every_cycles(spec: FrameSpec) -> int:
    """Every how many bus cycles (10 ms base) a frame with its DBC cycle time is sent."""
    return max(1, round(spec.cycle_time_s / CYCLE_S))


def put_values(vals: Any, fill: tuple[int, tuple[int, ...], Any, int, int], values: Any) -> bool:
    """A frame's application values from dict ``values`` into value row ``vals`` at the
    frame's place (`CanMatrix.fill`), each as ``float(value)``; False if any is missing, not a
    number, or the dict holds other keys too (`CanMatrix.encode_reference` then names the
    error)."""
    va, app, get, n, lo = fill
    try:
        if len(values) != n:
            return False
        got = list(map(float, get(values)))
        if lo >= 0:
            vals[lo : lo + n] = got
        else:
            for i, v in zip(app, got, strict=True):
                vals[va + i] = v
    except (KeyError, TypeError, ValueError):
        return False
    return True


@cache
def matrix() -> CanMatrix:
    """The shared, immutable CAN matrix of ebus.dbc."""
    return CanMatrix()


def pack_can_frame(frame_id: int, data: bytes, extended: bool | None = None) -> bytes:
    """One SocketCAN ``struct can_frame`` (16 bytes)."""
    if len(data) > 8:
        raise CanEncodeError(f"CAN 0x{frame_id:X}: classic CAN carries at most 8 bytes")
    if extended is None:
        extended = frame_id > 0x7FF
    raw_id = (frame_id & CAN_EFF_MASK) | (CAN_EFF_FLAG if extended else 0)
    return _CAN_FRAME.pack(raw_id, len(data), bytes(data).ljust(8, b"\0"))


def pack_can_frames(frames: Iterable[tuple[int, bytes]]) -> bytes:
    """Concatenate several frames for one UInt8MultiArray message."""
    return b"".join(pack_can_frame(fid, data) for fid, data in frames)


def unpack_can_frames(buf: bytes | bytearray | memoryview) -> Iterator[tuple[int, bytes]]:
    """Split N * 16 bytes into (CAN ID, payload) pairs; raises on a partial frame."""
    buf = bytes(buf)
    if len(buf) % CAN_FRAME_SIZE:
        raise CanDecodeError(f"CAN buffer of {len(buf)} bytes is not a multiple of 16")
    for raw_id, dlc, data in _CAN_FRAME.iter_unpack(buf):
        if dlc > 8:
            raise CanDecodeError(f"CAN frame with length {dlc} > 8")
        yield raw_id & CAN_EFF_MASK, data[:dlc]
