"""The CAN layer's kernel: one bus cycle of a sender or of a receiver, as row code.

The per-frame work of `ebus_msgs_py.canbus` (encode, range checks, E2E protection and the
SocketCAN wire format of a sender's cycle; unpacking, the E2E checks, the stream state machine
and decoding of a receiver's) runs here, written once in numba's subset of Python
(`ebus_msgs_py.kernels`): compiled, or interpreted on lists with the same results bit for bit.
The DBC is data, not code: `can_codec.table` compiles it into one flat row (frames, then
signals) that every call gets, so a matrix of any DBC runs through the same kernel. The Python
classes (`CanTransmitter`, `CanReceiver`, `CanMatrix`, `E2EStream`) keep their API by reading and
writing the rows; wire faults (random draws) stay theirs.

Rows: ``tab`` the matrix's table (`can_codec.FrameRow`, `can_codec.SignalRow`); ``vals`` a value
row of it (one value per signal of every frame); a sender's ``tx``: its frames' indices in the
table, in DBC order, and ``counters``: their alive counters, by the same position; a receiver's
``rxt``: one `RxEntry` per stream, and ``s``: the streams' rows (`e2e.StreamRow`, each followed
by its window). Bytes are uint8 arrays (compiled) or bytes / bytearray (interpreted).
"""

from __future__ import annotations

import sys
import time
import types
from dataclasses import dataclass
from importlib import resources
from typing import Any

import numpy as np

from ebus_msgs_py import can_codec, e2e, kernels, rows
from ebus_msgs_py.can_codec import (
    FT_ID,
    FT_LENGTH,
    FT_SIZE,
    decode_frame,
    encode_frame,
    frame_due,
)
from ebus_msgs_py.e2e import (
    COUNTER_MODULO,
    ST_GOOD,
    ST_LAST_VERDICT,
    ST_STATUS,
    V_BAD_CRC,
    stream_account,
    stream_check,
    stream_poll,
    verdict_valid,
)

CAN_FRAME_SIZE = 16  # a SocketCAN struct can_frame: u32 ID, u8 length, 3 pad bytes, 8 data bytes
CAN_EFF_FLAG = 0x80000000
CAN_EFF_MASK = 0x1FFFFFFF
CAN_DATA_AT = 8  # the data bytes' offset in a struct can_frame
CAN_MAX_DATA = 8


@dataclass(frozen=True)
class RxEntry:
    """One stream of a receiver: its frame's index in the table, its row's offset in ``s``."""

    frame: int
    at: int


_RX = rows.layout(RxEntry)
RX_SIZE, RX_FRAME, RX_AT = _RX.size, _RX.at("frame"), _RX.at("at")

#: what `can_step` does
OP_TRANSMIT, OP_RECEIVE, OP_POLL, OP_ENCODE, OP_DECODE = 0, 1, 2, 3, 4


def put_header(out: Any, o: int, frame_id: int, length: int) -> None:
    """The SocketCAN header of a frame at ``out[o:]``: little-endian u32 CAN ID (bit 31 set
    for an extended ID, above 0x7FF), the data length, 3 pad bytes."""
    raw = (frame_id & CAN_EFF_MASK) | (CAN_EFF_FLAG if frame_id > 0x7FF else 0)
    for i in range(4):
        out[o + i] = (raw >> (8 * i)) & 0xFF
    out[o + 4] = length
    for i in range(5, CAN_DATA_AT):
        out[o + i] = 0


def next_counter(c: float) -> float:
    """The alive counter after ``c`` (mod 16)."""
    return float((int(c) + 1) % COUNTER_MODULO)


def transmit(tab: Any, tx: Any, counters: Any, vals: Any, n: int, out: Any) -> int:
    """Bus cycle ``n`` of a sender into ``out`` (SocketCAN frames, one per due frame in DBC
    order, from the values in ``vals``, E2E protected with the alive counters); returns how
    many frames, the counters then advanced; or ``-(j + 1)`` when the frame at position ``j``
    refuses a value (nothing advanced: the caller raises the error)."""
    k = 0
    for j in range(len(tx)):
        f = int(tx[j])
        if not frame_due(tab, f, n):
            continue
        o = k * CAN_FRAME_SIZE
        length = int(tab[f * FT_SIZE + FT_LENGTH])
        if encode_frame(tab, f, vals, int(counters[j]), out, o + CAN_DATA_AT) != 0:
            return -(j + 1)
        put_header(out, o, int(tab[f * FT_SIZE + FT_ID]), length)
        for i in range(length, CAN_MAX_DATA):
            out[o + CAN_DATA_AT + i] = 0
        k += 1
    for j in range(len(tx)):
        if frame_due(tab, int(tx[j]), n):
            counters[j] = next_counter(counters[j])
    return k


def frame_of(tab: Any, rxt: Any, frame_id: int) -> int:
    """The position in ``rxt`` of the stream of ``frame_id``, -1 if the receiver has none."""
    for j in range(len(rxt) // RX_SIZE):
        if tab[int(rxt[j * RX_SIZE + RX_FRAME]) * FT_SIZE + FT_ID] == frame_id:
            return j
    return -1


def receive(tab: Any, rxt: Any, s: Any, vals: Any, buf: Any, now_ns: int) -> int:
    """One bus-cycle message ``buf`` (N SocketCAN frames) received at ``now_ns``: every frame of
    a stream of the receiver through its E2E check and state machine, a good one decoded into
    ``vals`` (its stream's ``good`` counted); returns N, or -1 for a message that is not frames
    (a partial frame or a length above 8: nothing taken). Frames of other IDs are skipped."""
    if len(buf) % CAN_FRAME_SIZE != 0:
        return -1
    m = len(buf) // CAN_FRAME_SIZE
    for k in range(m):
        if int(buf[k * CAN_FRAME_SIZE + 4]) > CAN_MAX_DATA:
            return -1
    for k in range(m):
        o = k * CAN_FRAME_SIZE
        raw = 0
        for i in range(4):
            raw |= int(buf[o + i]) << (8 * i)
        j = frame_of(tab, rxt, raw & CAN_EFF_MASK)
        if j < 0:
            continue  # a frame this node does not listen to: normal on a shared bus
        f, at = int(rxt[j * RX_SIZE + RX_FRAME]), int(rxt[j * RX_SIZE + RX_AT])
        n = int(buf[o + 4])
        verdict, lost = stream_check(s, at, buf, o + CAN_DATA_AT, n, now_ns)
        if verdict_valid(verdict):
            if n != tab[f * FT_SIZE + FT_LENGTH]:  # not the DBC's length: undecodable
                verdict = V_BAD_CRC
                s[at + ST_STATUS] = verdict
            else:
                decode_frame(tab, f, buf, o + CAN_DATA_AT, vals)
                s[at + ST_GOOD] += 1.0
        stream_account(s, at, verdict, lost)
        s[at + ST_LAST_VERDICT] = verdict
    return m


def poll(rxt: Any, s: Any, now_ns: int) -> None:
    """Every stream of a receiver polled at ``now_ns`` (`e2e.stream_poll`)."""
    for j in range(len(rxt) // RX_SIZE):
        stream_poll(s, int(rxt[j * RX_SIZE + RX_AT]), now_ns)


def can_step(
    op: int, tab: Any, nodes: Any, s: Any, vals: Any, buf: Any, out: Any, n: int, now_ns: int
) -> int:
    """The kernel's entry: `transmit` (``nodes``: tx, ``s``: counters, cycle ``n``), `receive`
    and `poll` (``nodes``: rxt, at ``now_ns``), or one frame ``n``'s `encode_frame` into ``out``
    (alive counter ``now_ns``) or `decode_frame` of ``buf`` (``OP_ENCODE``, ``OP_DECODE``)."""
    if op == OP_TRANSMIT:
        return transmit(tab, nodes, s, vals, n, out)
    if op == OP_RECEIVE:
        return receive(tab, nodes, s, vals, buf, now_ns)
    if op == OP_POLL:
        poll(nodes, s, now_ns)
        return 0
    if op == OP_ENCODE:
        return encode_frame(tab, n, vals, now_ns, out, 0)
    decode_frame(tab, n, buf, 0, vals)
    return 0


#: the DBC, hashed into the kernel's cache key with the sources (the table is an argument, not
#: frozen, but a DBC change recompiles all the same: one rule for every kernel of the project)
_DBC = types.ModuleType("ebus_msgs_py.ebus_dbc")
_DBC.__file__ = str(resources.files("ebus_msgs_py").joinpath("ebus.dbc"))  # can.dbc_path()

KERNEL = kernels.Kernel(
    can_step,
    (e2e, can_codec, sys.modules[__name__]),
    "the CAN layer",
    # measured on the 2-core machine (loaded): compiling 9-15 s; loading from the cache 0.02 s
    # after another kernel, 0.9 s as a process's first (numba's import included)
    compile_s=12.0,
    hashed=(rows, _DBC),
)

EMPTY_IN = np.frombuffer(b"", np.uint8)  # ``buf`` of the calls that read no bytes
EMPTY_ROW = np.zeros(0)
EMPTY_OUT = np.zeros(0, np.uint8)  # ``out`` of the calls that write no bytes


_entry: list[Any] = []  # the compiled entry point, once called (every call has the same types)


def call(*args: Any) -> int:
    """The compiled `can_step` on ``args`` (`kernels.Kernel.call`, its entry point kept here:
    every call passes the same types, Python ints and the same kinds of array)."""
    if _entry:
        return _entry[0](args)
    out, entry = KERNEL.first_call(args)
    _entry.append(entry)
    return out


def warm() -> float:
    """Compile the kernel, or load it from numba's cache, now (scripts/test.sh runs this before
    the suite's workers start); returns the seconds it took."""
    t0 = time.perf_counter()
    call(OP_POLL, EMPTY_ROW, EMPTY_ROW, EMPTY_ROW, EMPTY_ROW, EMPTY_IN, EMPTY_OUT, 0, 0)
    return time.perf_counter() - t0


def compiled() -> bool:
    """Whether the CAN layer's kernel runs compiled (`kernels.available`)."""
    return kernels.available()


def row(n: int, use_compiled: bool) -> Any:
    """A row of ``n`` zeros: a float64 array (compiled) or a list."""
    return np.zeros(n) if use_compiled else [0.0] * n
