"""Frame codecs compiled from the DBC: a flat table of every frame and signal, and the row code
that encodes and decodes a frame by it (integer bit operations, a kernel's subset of Python).

cantools stays the reference (``CanMatrix.encode_reference`` / ``decode_reference``, and what
the tests compare against over every frame and signal); this module only removes its
per-call overhead (bitstruct formats, dict building, conversion objects) on the hot path. The
table (`table`) is built at load time from whatever the cantools database holds: each signal's
start bit, length, signedness, its cantools conversion (scale and offset) and its DBC range, so
a signal added to the DBC is picked up without code. `encode_frame` and `decode_frame` are row
code (``ebus_msgs_py.kernels``): the CAN layer's kernel (``ebus_msgs_py.can_kernel``) runs them
compiled, `CanMatrix` and the interpreted path on lists, with the same results bit for bit.

Exactness: the row code computes cantools' own conversion formulas (``LinearConversion``:
``round((v - offset) / scale)`` and ``raw * scale + offset``; for a float value,
``LinearIntegerConversion``'s divmod path and ``IdentityConversion``'s ``round`` give the same),
so the bytes and the decoded values are identical (value tables: numbers in, numbers out, as
``decode_choices=False``). A frame the bit operations do not cover (a big-endian, float or
multiplexed signal) has no codec: `compile_frame` returns None and the caller uses cantools. A
raw value that does not fit its bits is not packed here either: the caller hands the frame to
cantools, which raises its own error (same message as before).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import cantools.database
from cantools.database.conversion import (
    IdentityConversion,
    LinearConversion,
    LinearIntegerConversion,
    NamedSignalConversion,
)

from ebus_msgs_py import rows
from ebus_msgs_py.e2e import COUNTER_MODULO, protect_at


@dataclass(frozen=True)
class SignalCodec:
    """One little-endian integer signal: ``raw = (payload >> start) & (2**length - 1)``, two's
    complement when signed. ``kind`` names cantools' conversion class (``identity``,
    ``linear_int``: integer scale and offset, ``linear``), ``scale`` and ``offset`` are the very
    objects that conversion holds (int or float, as cantools computes with them)."""

    name: str
    start: int
    length: int
    signed: bool
    kind: str
    scale: int | float
    offset: int | float

    @property
    def raw_bounds(self) -> tuple[int, int]:
        n = self.length
        return (-(1 << (n - 1)), (1 << (n - 1)) - 1) if self.signed else (0, (1 << n) - 1)


def compile_signal(sig: cantools.database.can.Signal) -> SignalCodec | None:
    """The codec of one signal, or None when the bit operations here do not cover it."""
    conv = sig.conversion
    if sig.byte_order != "little_endian" or sig.is_multiplexer or sig.multiplexer_ids:
        return None
    if isinstance(conv, NamedSignalConversion):
        # a value table: we encode numbers and decode without choices, which cantools does
        # through the plain conversion it wraps
        conv = getattr(conv, "_conversion", None)
    if conv is None or conv.is_float:
        return None
    if type(conv) is IdentityConversion:
        kind = "identity"
    elif type(conv) is LinearIntegerConversion:
        kind = "linear_int"
    elif type(conv) is LinearConversion:
        kind = "linear"
    else:
        return None
    return SignalCodec(
        sig.name, sig.start, sig.length, sig.is_signed, kind, conv.scale, conv.offset
    )


# --- the DBC as flat rows (a compiled kernel's tables) ---------------------------------------


@dataclass(frozen=True)
class FrameRow:
    """One frame of the table (`table`): its CAN ID, payload length, E2E data ID, every how many
    bus cycles it is sent, its signals' count, the offsets of its first signal's row in the
    table and of its first value in a value row, and whether the row code encodes it (1.0: a
    compiled codec, 0.0: cantools does)."""

    frame_id: int
    length: int
    data_id: int
    every: int
    n_signals: int
    signals_at: int
    values_at: int
    coded: bool


@dataclass(frozen=True)
class SignalRow:
    """One little-endian integer signal of the table: start bit, length, signedness, cantools'
    conversion as floats (``raw = round((x - offset) / scale)``, ``x = raw * scale + offset``:
    for a float value these equal cantools' formulas of every conversion class, the divmod path
    of ``LinearIntegerConversion`` included, which only differs for an int value), the DBC
    range, the raw range of the bits, and ``e2e``: 0 an application signal, `E2E_CRC` the CRC
    (packed as 0, then written by the E2E protection), `E2E_COUNTER` the alive counter."""

    start: int
    length: int
    signed: bool
    scale: float
    offset: float
    minimum: float
    maximum: float
    raw_min: int
    raw_max: int
    e2e: int


_FT, _SG = rows.layout(FrameRow), rows.layout(SignalRow)
FT_SIZE, SG_SIZE = _FT.size, _SG.size
FT_ID, FT_LENGTH, FT_DATA_ID = _FT.at("frame_id"), _FT.at("length"), _FT.at("data_id")
FT_EVERY, FT_N_SIGNALS = _FT.at("every"), _FT.at("n_signals")
FT_SIGNALS_AT, FT_VALUES_AT, FT_CODED = _FT.at("signals_at"), _FT.at("values_at"), _FT.at("coded")
SG_START, SG_LENGTH, SG_SIGNED = _SG.at("start"), _SG.at("length"), _SG.at("signed")
SG_SCALE, SG_OFFSET = _SG.at("scale"), _SG.at("offset")
SG_MIN, SG_MAX = _SG.at("minimum"), _SG.at("maximum")
SG_RAW_MIN, SG_RAW_MAX, SG_E2E = _SG.at("raw_min"), _SG.at("raw_max"), _SG.at("e2e")
E2E_CRC, E2E_COUNTER = 1, 2  # SignalRow.e2e of the CRC and of the alive counter
E2E_NAMES = {"CRC": E2E_CRC, "AliveCounter": E2E_COUNTER}
MAX_SIGNAL_BITS = 62  # the row code's raw values are int64: longer signals stay cantools'


def table(frames: Sequence[tuple[Any, int, int, FrameCodec | None, Sequence[tuple]]]) -> list:
    """The flat table of ``frames``: (frame ID, E2E data ID, every how many cycles it is sent,
    its codec or None, per signal (name, DBC minimum, DBC maximum)); the frame rows first (frame
    ``f`` at ``f * FT_SIZE``), then every signal row. A value row of the table has one value
    per signal of every frame, frame after frame (`FrameRow.values_at`)."""
    rows_f, rows_s, n_values = [], [], 0
    at = len(frames) * FT_SIZE
    for frame_id, data_id, every, codec, bounds in frames:
        sigs = codec.signals if codec is not None else ()
        n = len(sigs)
        coded = (
            codec is not None
            and codec.length >= 2
            and n == len(bounds)
            and all(s.length <= MAX_SIGNAL_BITS for s in sigs)
        )
        rows_f.append(
            FrameRow(
                frame_id,
                codec.length if codec else 0,
                data_id,
                every,
                n,
                at + len(rows_s) * SG_SIZE,
                n_values,
                coded,
            )
        )
        for s, (_, lo, hi) in zip(sigs, bounds, strict=False):
            raw_lo, raw_hi = s.raw_bounds
            rows_s.append(
                SignalRow(
                    s.start,
                    s.length,
                    s.signed,
                    float(s.scale),
                    float(s.offset),
                    lo,
                    hi,
                    raw_lo,
                    raw_hi,
                    E2E_NAMES.get(s.name, 0),
                )
            )
        n_values += n
    out: list[float] = []
    for r in (*rows_f, *rows_s):
        out.extend(rows.to_row(r))
    return out


# --- the row code: one frame's payload from its value row, and back ----------------------------


def frame_due(tab: Any, f: int, n: int) -> bool:
    """Whether frame ``f`` of table ``tab`` is sent in bus cycle ``n`` (10 ms base)."""
    return n % int(tab[f * FT_SIZE + FT_EVERY]) == 0


def put_bits(out: Any, o: int, start: int, length: int, raw: int) -> None:
    """OR the ``length`` low bits of ``raw`` (two's complement) into the little-endian payload
    at ``out[o:]`` from bit ``start`` on (the bits there are 0)."""
    u = raw & ((1 << length) - 1)
    pos, rem = start, length
    while rem > 0:
        i, sh = o + (pos >> 3), pos & 7
        k = min(8 - sh, rem)
        out[i] = out[i] | ((u & ((1 << k) - 1)) << sh)
        u >>= k
        pos += k
        rem -= k


def get_bits(buf: Any, b: int, start: int, length: int, signed: bool) -> int:
    """The raw value of the ``length`` bits from bit ``start`` of the little-endian payload at
    ``buf[b:]`` (two's complement when ``signed``)."""
    r, pos, rem, sh_out = 0, start, length, 0
    while rem > 0:
        i, sh = b + (pos >> 3), pos & 7
        k = min(8 - sh, rem)
        r |= ((int(buf[i]) >> sh) & ((1 << k) - 1)) << sh_out
        sh_out += k
        pos += k
        rem -= k
    if signed and (r >> (length - 1)) & 1:
        r -= 1 << length
    return r


def encode_frame(tab: Any, f: int, vals: Any, counter: int, out: Any, o: int) -> int:
    """Frame ``f``'s payload into ``out[o : o + length]`` from its values in value row ``vals``
    (physical units; the CRC's and the alive counter's are not read) with alive counter
    ``counter``, E2E protected; 0, or ``i + 1`` when its signal ``i`` is refused: not finite or
    outside its DBC range (checked first, over every signal, in DBC order), or a raw value that
    does not fit its bits. The frame must be coded (`FrameRow.coded`)."""
    fa = f * FT_SIZE
    length, n = int(tab[fa + FT_LENGTH]), int(tab[fa + FT_N_SIGNALS])
    sa, va = int(tab[fa + FT_SIGNALS_AT]), int(tab[fa + FT_VALUES_AT])
    for i in range(n):
        g = sa + i * SG_SIZE
        if tab[g + SG_E2E] == 0.0:
            x = vals[va + i]
            if not math.isfinite(x) or x < tab[g + SG_MIN] or x > tab[g + SG_MAX]:
                return i + 1
    for i in range(length):
        out[o + i] = 0
    for i in range(n):
        g = sa + i * SG_SIZE
        e2e = tab[g + SG_E2E]
        x = 0.0 if e2e == E2E_CRC else vals[va + i]
        if e2e == E2E_COUNTER:
            x = float(counter % COUNTER_MODULO)
        raw = round((x - tab[g + SG_OFFSET]) / tab[g + SG_SCALE])
        if raw < tab[g + SG_RAW_MIN] or raw > tab[g + SG_RAW_MAX]:
            return i + 1
        put_bits(out, o, int(tab[g + SG_START]), int(tab[g + SG_LENGTH]), raw)
    protect_at(int(tab[fa + FT_DATA_ID]), out, o, length, counter)
    return 0


def decode_frame(tab: Any, f: int, buf: Any, b: int, vals: Any) -> None:
    """Every signal's physical value of frame ``f``'s payload at ``buf[b:]`` (its DBC length)
    into value row ``vals`` (CRC and alive counter included). The frame must be coded."""
    fa = f * FT_SIZE
    n, sa, va = (
        int(tab[fa + FT_N_SIGNALS]),
        int(tab[fa + FT_SIGNALS_AT]),
        int(tab[fa + FT_VALUES_AT]),
    )
    for i in range(n):
        g = sa + i * SG_SIZE
        raw = get_bits(
            buf, b, int(tab[g + SG_START]), int(tab[g + SG_LENGTH]), tab[g + SG_SIGNED] != 0.0
        )
        vals[va + i] = raw * tab[g + SG_SCALE] + tab[g + SG_OFFSET]


class FrameCodec:
    """One frame the row code encodes and decodes (`encode_frame`, `decode_frame`, over the
    rows of `table`): its payload length and its signals, in DBC order."""

    def __init__(self, length: int, signals: tuple[SignalCodec, ...]) -> None:
        self.length = length
        self.signals = signals


def compile_frame(msg: cantools.database.can.Message) -> FrameCodec | None:
    """The codec of one DBC frame, or None when any of its signals is not covered."""
    if msg.is_container or msg.is_multiplexed():
        return None
    signals = tuple(compile_signal(s) for s in msg.signals)
    if any(s is None for s in signals):
        return None
    return FrameCodec(msg.length, signals)  # type: ignore[arg-type]
