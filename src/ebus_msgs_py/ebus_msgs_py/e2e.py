"""End-to-end protection of CAN frames, after the AUTOSAR E2E Profile 1 idea.

Layout used by every frame of ebus.dbc: byte 0 holds the CRC, the low nibble of byte 1 the 4-bit
alive counter. The CRC is CRC-8 SAE J1850 (polynomial 0x1D, initial value 0xFF, final XOR 0xFF;
check value 0x4B over b"123456789") computed over the frame's 16-bit data ID (low byte, then high
byte) followed by payload bytes 1..7. The data ID (DBC attribute ``E2EDataID``) makes a frame that
landed under the wrong CAN ID fail its check.

The receiver side has two layers, in the manner of AUTOSAR E2E (a profile check per frame, then
the E2E state machine over a window of recent checks), so that an isolated lost or corrupt frame
is tolerated and counted while a sustained loss makes the stream unusable:

- `E2EChecker` classifies every received frame (CRC, alive counter continuity) and, by polling,
  the absence of frames (a per-frame verdict, `E2EStatus`).
- `E2EStream` keeps a window of the last ``window_checks`` checks, one per expected frame slot
  (OK, ERROR or MISSING), and the stream state `E2EState` NODATA -> INIT -> VALID <-> INVALID
  with the thresholds of `E2EParams`. A consumer acts on the last good values only while the
  stream is VALID; in VALID a slot that was lost or corrupt is bridged by the last good values
  (at most ``max_bad_run`` slots old). docs/FAULTS.md has the state diagram and the parameters.

Both are row code (``ebus_msgs_py.kernels``): a stream's whole state is one flat row
(`StreamRow`, its window after it), stepped by `checker_check`, `stream_check`,
`stream_account` and `stream_poll`, which the CAN layer's kernel (``ebus_msgs_py.can_kernel``)
runs compiled; the classes are views of their rows that run the same functions interpreted.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from ebus_msgs_py import rows
from ebus_msgs_py.params import param

CRC8_POLY = 0x1D
CRC8_INIT = 0xFF
CRC8_XOR_OUT = 0xFF
COUNTER_MODULO = 16


def _make_table() -> tuple[int, ...]:
    table = []
    for byte in range(256):
        crc = byte
        for _ in range(8):
            crc = ((crc << 1) ^ CRC8_POLY) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
        table.append(crc)
    return tuple(table)


_TABLE = _make_table()


def crc8_j1850(data: bytes | bytearray | memoryview, crc: int = CRC8_INIT) -> int:
    """CRC-8 SAE J1850 of ``data`` (final XOR applied)."""
    table = _TABLE
    for b in data:
        crc = table[crc ^ b]
    return crc ^ CRC8_XOR_OUT


def crc_at(data_id: int, buf: Any, at: int, n: int) -> int:
    """CRC of the ``n``-byte payload at ``buf[at:]`` (row code): data ID (little endian) then
    payload bytes 1..n-1."""
    table = _TABLE
    crc = table[CRC8_INIT ^ (data_id & 0xFF)]
    crc = table[crc ^ ((data_id >> 8) & 0xFF)]
    for i in range(at + 1, at + n):
        crc = table[crc ^ int(buf[i])]
    return crc ^ CRC8_XOR_OUT


def frame_crc(data_id: int, payload: bytes | bytearray) -> int:
    """CRC of one 8-byte frame: data ID (little endian) then bytes 1..7 of the payload."""
    return crc_at(data_id, payload, 0, len(payload))


def protect_at(data_id: int, buf: Any, at: int, n: int, counter: int) -> None:
    """Write ``counter`` (mod 16) and the CRC into the ``n``-byte payload at ``buf[at:]`` in
    place (row code)."""
    buf[at + 1] = (int(buf[at + 1]) & 0xF0) | (counter % COUNTER_MODULO)
    buf[at] = crc_at(data_id, buf, at, n)


def protect(data_id: int, payload: bytearray, counter: int) -> None:
    """Write ``counter`` (mod 16) and the CRC into ``payload`` in place."""
    protect_at(data_id, payload, 0, len(payload), counter)


class E2EStatus(enum.Enum):
    """Receiver-side verdict on one frame (or on the absence of one)."""

    OK = "ok"
    OK_SOME_LOST = "ok_some_lost"  # good frame after a counter jump of 2..max_counter_gap
    BAD_CRC = "bad_crc"
    REPEATED = "repeated_counter"
    SKIPPED = "skipped_counter"
    TIMEOUT = "timeout"
    NO_DATA = "no_data"  # nothing received yet

    @property
    def valid(self) -> bool:
        """True when a consumer may act on the data."""
        return self is E2EStatus.OK or self is E2EStatus.OK_SOME_LOST


# --- the receive state machine -----------------------------------------------------------------


class E2EState(enum.IntEnum):
    """State of one received frame stream (AUTOSAR E2E state machine; the value is what
    /diagnostics reports as ``e2e_state.<frame>``)."""

    NODATA = 0  # nothing received yet
    INIT = 1  # frames arrive, not yet enough good ones in a row
    VALID = 2  # a consumer may act on the last good values
    INVALID = 3  # sustained loss or corruption: a consumer must not act; recovers by itself


class Check(enum.IntEnum):
    """What one expected frame slot brought (one window entry)."""

    OK = 0  # a good frame (CRC, counter continuous or within the accepted gap)
    ERROR = 1  # a corrupt frame (CRC, undecodable) or a counter out of sequence
    MISSING = 2  # no new frame in its slot (lost, late, or a repeated counter)


@dataclass(frozen=True)
class E2EParams:
    """Thresholds of the receive state machine. Counts are frame slots (one slot per DBC cycle
    time of the frame: 10 ms or 20 ms). All values assumed (our choice, docs/FAULTS.md says
    why; AUTOSAR leaves them to the configuration of each signal group).

    - ``max_counter_gap`` [slots]: a counter jump of up to this many steps is a good frame
      after ``gap - 1`` lost ones (AUTOSAR Profile 1 MaxDeltaCounter); a larger jump without a
      detected loss is an ERROR.
    - ``window_checks`` [slots]: length of the window of recent checks (WindowSize).
    - ``min_ok_init``, ``max_error_init`` [slots]: NODATA/INIT -> VALID once the window holds at
      least ``min_ok_init`` OK and at most ``max_error_init`` ERROR checks.
    - ``min_ok_valid``, ``max_error_valid`` [slots]: VALID stays VALID while the (full) window
      holds at least ``min_ok_valid`` OK and at most ``max_error_valid`` ERROR checks.
    - ``max_bad_run`` [slots]: more than this many slots in a row without a good frame make the
      stream INVALID at once (the timeout: a dead sender is caught after ``max_bad_run + 1``
      slots, not after a whole window). Within VALID the last good values bridge such a run.
    - ``recovery_ok_run`` [slots]: INVALID -> VALID after this many good frames in a row (and
      the window's ERROR count back within ``max_error_valid``).
    - ``arrival_margin`` [1, fraction of a slot]: a slot counts as MISSING once this much of
      the next slot has passed without a frame (jitter allowance of a realtime bus; in
      lockstep frames arrive exactly on their slot).
    """

    max_counter_gap: int = 3
    window_checks: int = 10
    min_ok_init: int = 1
    max_error_init: int = 1
    min_ok_valid: int = 3
    max_error_valid: int = 6
    max_bad_run: int = 4
    recovery_ok_run: int = 5
    arrival_margin: float = 0.5

    def __post_init__(self) -> None:
        def need(ok: bool, what: str) -> None:
            if not ok:
                raise ValueError(f"E2E parameters: {what}")

        for name in (
            "max_counter_gap",
            "window_checks",
            "min_ok_init",
            "min_ok_valid",
            "recovery_ok_run",
        ):
            need(int(getattr(self, name)) >= 1, f"{name} must be >= 1 slot")
        for name in ("max_error_init", "max_error_valid", "max_bad_run"):
            need(int(getattr(self, name)) >= 0, f"{name} must be >= 0 slots")
        need(self.max_counter_gap < COUNTER_MODULO, "max_counter_gap must be below 16")
        w = self.window_checks
        need(self.min_ok_init <= w and self.min_ok_valid <= w, "a min_ok_* exceeds the window")
        need(self.recovery_ok_run <= w, "recovery_ok_run exceeds the window")
        need(0.0 < self.arrival_margin < 1.0, "arrival_margin must be in (0, 1)")

    def invalid_after_s(self, slot_s: float) -> float:
        """Time from the last good frame's arrival to the poll that sees a silent stream
        INVALID (``max_bad_run + 1`` missing slots, each counted ``arrival_margin`` late)."""
        return (self.max_bad_run + 1 + self.arrival_margin) * slot_s


DEFAULT_E2E = E2EParams()


@dataclass(frozen=True)
class E2EReceiveParams:
    """The `E2EParams` of an ECU as node parameters: the ``e2e_*`` block of its params file
    (bcu.yaml, mcu.yaml, vcu.yaml; recorded with every run, ``--param bcu.e2e_...`` changes one).
    A "cycle" here is a frame slot: one DBC cycle time of the frame judged (10 or 20 ms). The ECU
    params classes inherit it; `EcuRuntime` builds its receiver from `e2e`."""

    e2e_max_counter_gap_cycles: int = param(
        "E2E: largest alive-counter jump (in frame slots) still a good frame (MaxDeltaCounter)",
        1,
        15,
    )
    e2e_window_cycles: int = param("E2E: window of recent frame-slot checks", 1, 100)
    e2e_min_ok_init_cycles: int = param("E2E: good frames in the window to leave INIT", 1, 100)
    e2e_max_error_init_cycles: int = param("E2E: corrupt frames tolerated in INIT", 0, 100)
    e2e_min_ok_valid_cycles: int = param("E2E: good frames the full window needs in VALID", 1, 100)
    e2e_max_error_valid_cycles: int = param("E2E: corrupt frames tolerated in the window", 0, 100)
    e2e_max_bad_run_cycles: int = param(
        "E2E: bad slots in a row tolerated (bridged by the last good values); more: INVALID",
        0,
        100,
    )
    e2e_recovery_ok_run_cycles: int = param(
        "E2E: good frames in a row that make an INVALID stream VALID again", 1, 100
    )
    e2e_arrival_margin_ratio: float = param(
        "E2E: fraction of the next slot after which a slot without a frame counts as missing",
        0.01,
        0.99,
        unit="1",
    )

    def e2e(self) -> E2EParams:
        """The state machine's thresholds (ValueError naming the inconsistency)."""
        return E2EParams(
            max_counter_gap=self.e2e_max_counter_gap_cycles,
            window_checks=self.e2e_window_cycles,
            min_ok_init=self.e2e_min_ok_init_cycles,
            max_error_init=self.e2e_max_error_init_cycles,
            min_ok_valid=self.e2e_min_ok_valid_cycles,
            max_error_valid=self.e2e_max_error_valid_cycles,
            max_bad_run=self.e2e_max_bad_run_cycles,
            recovery_ok_run=self.e2e_recovery_ok_run_cycles,
            arrival_margin=self.e2e_arrival_margin_ratio,
        )


# --- the row code: a stream's state as one flat row ----------------------------------------------


@dataclass(frozen=True)
class StreamRow:
    """The row of one received frame stream (`E2EStream`; a receiver keeps those of all its
    streams in one row): the checker's configuration and state (`E2EChecker`), the stream's
    slot and thresholds (`E2EParams`), its state, counts and window bookkeeping, the verdict on
    the last frame received and how many good frames were decoded (``good``, for a receiver's
    values). The window of the last checks follows the row, ``window_checks`` slots (a ring
    from ``window_head``, ``window_len`` long). Verdicts, states and checks are their codes
    (``V_*``, ``X_*``, ``C_*``)."""

    data_id: int
    timeout_ns: int
    max_counter_gap: int
    last_counter: int | None
    last_rx_ns: int | None
    status: int
    last_gap: int
    slot_ns: int
    window_checks: int
    min_ok_init: int
    max_error_init: int
    min_ok_valid: int
    max_error_valid: int
    max_bad_run: int
    recovery_ok_run: int
    arrival_margin: float
    state: int
    reason: int
    ok: int
    errors: int
    lost: int
    invalid_entries: int
    recoveries: int
    ok_run: int
    bad_run: int
    last_bad: int
    window_len: int
    window_head: int
    window_ok: int
    window_err: int
    last_arrival_ns: int | None
    marked_missing: int
    last_verdict: int
    good: int


_ST = rows.layout(StreamRow)
ST_DATA_ID, ST_TIMEOUT_NS, ST_MAX_GAP = (
    _ST.at(n) for n in ("data_id", "timeout_ns", "max_counter_gap")
)
ST_LAST_COUNTER, ST_LAST_RX_NS = _ST.at("last_counter"), _ST.at("last_rx_ns")
ST_STATUS, ST_LAST_GAP, ST_SLOT_NS = _ST.at("status"), _ST.at("last_gap"), _ST.at("slot_ns")
ST_WINDOW_CHECKS, ST_MIN_OK_INIT = _ST.at("window_checks"), _ST.at("min_ok_init")
ST_MAX_ERROR_INIT, ST_MIN_OK_VALID = _ST.at("max_error_init"), _ST.at("min_ok_valid")
ST_MAX_ERROR_VALID, ST_MAX_BAD_RUN = _ST.at("max_error_valid"), _ST.at("max_bad_run")
ST_RECOVERY_OK_RUN, ST_ARRIVAL_MARGIN = _ST.at("recovery_ok_run"), _ST.at("arrival_margin")
ST_STATE, ST_REASON, ST_OK, ST_ERRORS = (_ST.at(n) for n in ("state", "reason", "ok", "errors"))
ST_LOST, ST_INVALID_ENTRIES = _ST.at("lost"), _ST.at("invalid_entries")
ST_RECOVERIES, ST_OK_RUN, ST_BAD_RUN = _ST.at("recoveries"), _ST.at("ok_run"), _ST.at("bad_run")
ST_LAST_BAD, ST_WINDOW_LEN, ST_WINDOW_HEAD = (
    _ST.at(n) for n in ("last_bad", "window_len", "window_head")
)
ST_WINDOW_OK, ST_WINDOW_ERR = _ST.at("window_ok"), _ST.at("window_err")
ST_LAST_ARRIVAL_NS, ST_MARKED_MISSING = _ST.at("last_arrival_ns"), _ST.at("marked_missing")
ST_LAST_VERDICT, ST_GOOD = _ST.at("last_verdict"), _ST.at("good")
ST_WINDOW = _ST.size  # the window's first slot
#: the checker's part of the row (`E2EChecker` holds these alone)
CHECKER_FIELDS = (
    ST_DATA_ID,
    ST_TIMEOUT_NS,
    ST_MAX_GAP,
    ST_LAST_COUNTER,
    ST_LAST_RX_NS,
    ST_STATUS,
    ST_LAST_GAP,
)

#: verdict codes (`E2EStatus`, in its order), state codes (`E2EState`), check codes (`Check`)
V_OK, V_OK_SOME_LOST, V_BAD_CRC, V_REPEATED, V_SKIPPED, V_TIMEOUT, V_NO_DATA = (
    float(i) for i in range(7)
)
X_NODATA, X_INIT, X_VALID, X_INVALID = (float(i) for i in range(4))
C_OK, C_ERROR, C_MISSING = (float(i) for i in range(3))
STATUSES = tuple(E2EStatus)  # by code
STATES = tuple(E2EState)
assert [s.name for s in STATUSES] == [
    "OK",
    "OK_SOME_LOST",
    "BAD_CRC",
    "REPEATED",
    "SKIPPED",
    "TIMEOUT",
    "NO_DATA",
]
assert [int(s) for s in STATES] == [0, 1, 2, 3] and [int(c) for c in Check] == [0, 1, 2]
STATUS_CODE = {s: float(i) for i, s in enumerate(STATUSES)}


def stream_size(params: E2EParams) -> int:
    """Length of a stream's row with thresholds ``params`` (the window follows `StreamRow`)."""
    return ST_WINDOW + params.window_checks


def verdict_valid(v: float) -> bool:
    """`E2EStatus.valid` of verdict code ``v``."""
    return v in (V_OK, V_OK_SOME_LOST)


def checker_check(s: Any, at: int, buf: Any, b: int, n: int, now_ns: int) -> float:
    """`E2EChecker.check` of the ``n``-byte payload at ``buf[b:]`` on the stream row at
    ``s[at:]``: the verdict's code."""
    if n < 2 or crc_at(int(s[at + ST_DATA_ID]), buf, b, n) != int(buf[b]):
        s[at + ST_STATUS] = V_BAD_CRC
        return V_BAD_CRC
    counter = int(buf[b + 1]) & 0x0F
    last = s[at + ST_LAST_COUNTER]
    if last != last:  # None: the first frame
        verdict = V_OK
        s[at + ST_LAST_GAP] = 1.0
    else:
        gap = (counter - int(last)) % COUNTER_MODULO
        s[at + ST_LAST_GAP] = float(gap)
        if gap == 0:
            verdict = V_REPEATED
        elif gap > s[at + ST_MAX_GAP]:
            verdict = V_SKIPPED
        elif gap > 1:
            verdict = V_OK_SOME_LOST
        else:
            verdict = V_OK
    if verdict != V_REPEATED:
        s[at + ST_LAST_COUNTER] = float(counter)
        s[at + ST_LAST_RX_NS] = float(now_ns)
    s[at + ST_STATUS] = verdict
    return verdict


def checker_poll(s: Any, at: int, now_ns: int) -> float:
    """`E2EChecker.poll` on the stream row at ``s[at:]``: the status code."""
    last = s[at + ST_LAST_RX_NS]
    if last == last and now_ns - last > s[at + ST_TIMEOUT_NS]:
        s[at + ST_STATUS] = V_TIMEOUT
    return s[at + ST_STATUS]


def stream_check(s: Any, at: int, buf: Any, b: int, n: int, now_ns: int) -> tuple[float, float]:
    """The first half of `E2EStream.frame` on the row at ``s[at:]``: (verdict code, slots the
    counter says were lost before this frame) of the payload at ``buf[b : b + n]``."""
    verdict = checker_check(s, at, buf, b, n, now_ns)
    seen = s[at + ST_BAD_RUN]  # slots since the last good frame already counted (lost or bad)
    lost = s[at + ST_LAST_GAP] - 1.0 - seen  # further slots the counter says were lost
    if verdict == V_SKIPPED and seen > 0:
        # a counter jump after a loss this stream already saw by its missing slots: the
        # sender went on counting (resynchronise; the state machine wants a good run). The
        # 4-bit counter may have wrapped: the slots still unaccounted come from the time.
        verdict = V_OK_SOME_LOST
        s[at + ST_STATUS] = verdict
        slots = round((now_ns - s[at + ST_LAST_ARRIVAL_NS]) / s[at + ST_SLOT_NS])
        lost = slots - 1.0 - s[at + ST_MARKED_MISSING]
    s[at + ST_LAST_ARRIVAL_NS] = float(now_ns)
    s[at + ST_MARKED_MISSING] = 0.0
    return verdict, lost


def stream_account(s: Any, at: int, verdict: float, lost: float) -> None:
    """The second half of `E2EStream.frame`: the checks a frame with ``verdict`` (after its
    decoding) and ``lost`` slots before it bring into the window."""
    if verdict_valid(verdict):
        for _ in range(int(lost) if lost > 0 else 0):
            stream_add(s, at, C_MISSING, V_TIMEOUT)  # lost, seen by the counter
        stream_add(s, at, C_OK, verdict)
    elif verdict == V_REPEATED:
        stream_add(s, at, C_MISSING, verdict)  # no new data in this slot
    else:
        stream_add(s, at, C_ERROR, verdict)


def stream_poll(s: Any, at: int, now_ns: int) -> float:
    """`E2EStream.poll` on the row at ``s[at:]``: the state's code."""
    last = s[at + ST_LAST_ARRIVAL_NS]
    if last != last:
        return s[at + ST_STATE]
    elapsed = (now_ns - last) / s[at + ST_SLOT_NS] - s[at + ST_ARRIVAL_MARGIN]
    missing = int(elapsed) if elapsed > 0 else 0
    while s[at + ST_MARKED_MISSING] < missing:
        s[at + ST_MARKED_MISSING] += 1.0
        stream_add(s, at, C_MISSING, V_TIMEOUT)
    return s[at + ST_STATE]


def stream_add(s: Any, at: int, check: float, verdict: float) -> None:
    """One slot's ``check`` into the window (the oldest out once it is full), the counts, and
    the state machine's transition."""
    w, n, head = (
        int(s[at + ST_WINDOW_CHECKS]),
        int(s[at + ST_WINDOW_LEN]),
        int(s[at + ST_WINDOW_HEAD]),
    )
    if n < w:
        s[at + ST_WINDOW + (head + n) % w] = check
        s[at + ST_WINDOW_LEN] = float(n + 1)
    else:
        old = s[at + ST_WINDOW + head]
        s[at + ST_WINDOW + head] = check
        s[at + ST_WINDOW_HEAD] = float((head + 1) % w)
        if old == C_OK:
            s[at + ST_WINDOW_OK] -= 1.0
        elif old == C_ERROR:
            s[at + ST_WINDOW_ERR] -= 1.0
    if check == C_OK:
        s[at + ST_OK] += 1.0
        s[at + ST_WINDOW_OK] += 1.0
        s[at + ST_OK_RUN] += 1.0
        s[at + ST_BAD_RUN] = 0.0
    else:
        if check == C_ERROR:
            s[at + ST_ERRORS] += 1.0
            s[at + ST_WINDOW_ERR] += 1.0
        else:
            s[at + ST_LOST] += 1.0
        s[at + ST_OK_RUN] = 0.0
        s[at + ST_BAD_RUN] += 1.0
        s[at + ST_LAST_BAD] = verdict
    stream_transition(s, at)


def stream_transition(s: Any, at: int) -> None:
    """The state machine's step after a check (module docstring; docs/FAULTS.md)."""
    state, ok, err = s[at + ST_STATE], s[at + ST_WINDOW_OK], s[at + ST_WINDOW_ERR]
    bad_run = s[at + ST_BAD_RUN]
    full = s[at + ST_WINDOW_LEN] >= s[at + ST_WINDOW_CHECKS]
    if state in (X_NODATA, X_INIT):
        if ok >= s[at + ST_MIN_OK_INIT] and err <= s[at + ST_MAX_ERROR_INIT] and bad_run == 0:
            s[at + ST_STATE] = X_VALID
        elif err > s[at + ST_MAX_ERROR_INIT] or bad_run > s[at + ST_MAX_BAD_RUN]:
            stream_invalid(s, at)
        else:
            s[at + ST_STATE] = X_INIT
    elif state == X_VALID:
        if (
            bad_run > s[at + ST_MAX_BAD_RUN]
            or err > s[at + ST_MAX_ERROR_VALID]
            or (full and ok < s[at + ST_MIN_OK_VALID])
        ):
            stream_invalid(s, at)
    elif s[at + ST_OK_RUN] >= s[at + ST_RECOVERY_OK_RUN] and err <= s[at + ST_MAX_ERROR_VALID]:
        s[at + ST_STATE] = X_VALID
        s[at + ST_RECOVERIES] += 1.0


def stream_invalid(s: Any, at: int) -> None:
    s[at + ST_STATE] = X_INVALID
    s[at + ST_REASON] = s[at + ST_LAST_BAD]
    s[at + ST_INVALID_ENTRIES] += 1.0


# --- the record API: the checker and the stream as views of their rows --------------------------


class _Slot:
    """An attribute of a checker or stream that lives in its row (``obj._s[obj._at + at]``):
    ``kind`` int, ``opt`` (int or None: NaN), ``status`` (`E2EStatus`), ``state`` (`E2EState`)."""

    def __init__(self, at: int, kind: str = "int") -> None:
        self.at, self.kind = at, kind

    def __get__(self, obj: Any, owner: Any = None) -> Any:
        if obj is None:
            return self
        v = obj._s[obj._at + self.at]
        if self.kind == "int":
            return int(v)
        if self.kind == "status":
            return STATUSES[int(v)]
        if self.kind == "state":
            return STATES[int(v)]
        return None if v != v else int(v)

    def __set__(self, obj: Any, value: Any) -> None:
        if self.kind == "status":
            value = STATUS_CODE[value]
        obj._s[obj._at + self.at] = math.nan if value is None else float(value)


class E2EChecker:
    """Checks one frame stream: CRC, alive counter continuity and timeout.

    ``max_counter_gap`` is how many counter steps in one go are still accepted as OK (1 means every
    frame must arrive; 2 tolerates one lost frame). ``timeout_ns`` is how long without a frame makes
    the stream TIMEOUT (three missed cycles: docs/INTERFACES.md, CAN matrix and E2E). Its state
    lives in a `StreamRow` (its own, or its stream's once an `E2EStream` takes it); the row code
    is `checker_check` and `checker_poll`.
    """

    data_id = _Slot(ST_DATA_ID)
    timeout_ns = _Slot(ST_TIMEOUT_NS)
    max_counter_gap = _Slot(ST_MAX_GAP)
    last_counter = _Slot(ST_LAST_COUNTER, "opt")
    last_rx_ns = _Slot(ST_LAST_RX_NS, "opt")
    status = _Slot(ST_STATUS, "status")
    last_gap = _Slot(
        ST_LAST_GAP
    )  # counter steps from the previous good frame to the last one checked

    def __init__(
        self,
        data_id: int,
        timeout_ns: int,
        max_counter_gap: int = 1,
        last_counter: int | None = None,
        last_rx_ns: int | None = None,
        status: E2EStatus = E2EStatus.NO_DATA,
        last_gap: int = 1,
    ) -> None:
        self._s, self._at = [0.0] * ST_WINDOW, 0
        self.data_id, self.timeout_ns, self.max_counter_gap = data_id, timeout_ns, max_counter_gap
        self.last_counter, self.last_rx_ns, self.status = last_counter, last_rx_ns, status
        self.last_gap = last_gap

    def __repr__(self) -> str:
        fields = (
            "data_id",
            "timeout_ns",
            "max_counter_gap",
            "last_counter",
            "last_rx_ns",
            "status",
            "last_gap",
        )
        return f"E2EChecker({', '.join(f'{n}={getattr(self, n)!r}' for n in fields)})"

    def check(self, payload: bytes | bytearray, now_ns: int) -> E2EStatus:
        """Classify one received frame; updates the stream state and returns the verdict."""
        return STATUSES[int(checker_check(self._s, self._at, payload, 0, len(payload), now_ns))]

    def poll(self, now_ns: int) -> E2EStatus:
        """Status of the stream at ``now_ns`` without a new frame (detects timeout)."""
        return STATUSES[int(checker_poll(self._s, self._at, now_ns))]


class E2EStream:
    """One received frame stream: the per-frame `E2EChecker` and the state machine over a window
    of the last ``params.window_checks`` slot checks (module docstring; docs/FAULTS.md).

    Feed every received payload to `frame` and call `poll` once per receiver cycle (it counts
    the slots that passed without a frame). `state` / `status` say whether a consumer may act.
    The state is one `StreamRow` (the stream's own, or its place in a receiver's row: `bind`),
    stepped by the row code (`stream_check`, `stream_account`, `stream_poll`).
    """

    state = _Slot(ST_STATE, "state")
    reason = _Slot(ST_REASON, "status")  # what made the stream INVALID (the last time)
    ok = _Slot(ST_OK)  # totals since start, by check
    errors = _Slot(ST_ERRORS)
    lost = _Slot(ST_LOST)
    invalid_entries = _Slot(ST_INVALID_ENTRIES)  # transitions into INVALID
    recoveries = _Slot(ST_RECOVERIES)  # INVALID -> VALID
    ok_run = _Slot(ST_OK_RUN)
    bad_run = _Slot(ST_BAD_RUN)
    slot_ns = _Slot(ST_SLOT_NS)

    def __init__(self, checker: E2EChecker, slot_ns: int, params: E2EParams = DEFAULT_E2E) -> None:
        self.checker, self.params = checker, params
        s = [0.0] * stream_size(params)
        for i in CHECKER_FIELDS:
            s[i] = float(checker._s[checker._at + i])
        p = params
        for at, v in (
            (ST_SLOT_NS, slot_ns),
            (ST_WINDOW_CHECKS, p.window_checks),
            (ST_MIN_OK_INIT, p.min_ok_init),
            (ST_MAX_ERROR_INIT, p.max_error_init),
            (ST_MIN_OK_VALID, p.min_ok_valid),
            (ST_MAX_ERROR_VALID, p.max_error_valid),
            (ST_MAX_BAD_RUN, p.max_bad_run),
            (ST_RECOVERY_OK_RUN, p.recovery_ok_run),
            (ST_ARRIVAL_MARGIN, p.arrival_margin),
            (ST_STATE, X_NODATA),
            (ST_REASON, V_NO_DATA),
            (ST_LAST_BAD, V_NO_DATA),
            (ST_LAST_ARRIVAL_NS, math.nan),
            (ST_LAST_VERDICT, V_NO_DATA),
        ):
            s[at] = float(v)
        self._s, self._at = s, 0
        checker._s, checker._at = s, 0

    def bind(self, row: Any, at: int) -> None:
        """Move the stream's state (and its checker's) to ``row[at : at + stream_size]`` and
        keep it there (a receiver's row of all its streams)."""
        n = stream_size(self.params)
        row[at : at + n] = self._s[self._at : self._at + n]
        self._s, self._at = row, at
        self.checker._s, self.checker._at = row, at

    @property
    def status(self) -> E2EStatus:
        """OK while VALID, NO_DATA before the first VALID, else why the stream is INVALID."""
        state = self._s[self._at + ST_STATE]
        if state == X_VALID:
            return E2EStatus.OK
        if state == X_INVALID:
            return STATUSES[int(self._s[self._at + ST_REASON])]
        return E2EStatus.NO_DATA

    def frame(
        self,
        payload: bytes | bytearray,
        now_ns: int,
        decode: Callable[[bytes | bytearray], Any] | None = None,
    ) -> tuple[E2EStatus, Any]:
        """Check one received payload -> (per-frame verdict, ``decode(payload)`` of a good
        frame or None). A good frame that ``decode`` refuses (ValueError) is an ERROR."""
        s, at = self._s, self._at
        verdict, lost = stream_check(s, at, payload, 0, len(payload), now_ns)
        values = None
        if verdict_valid(verdict) and decode is not None:
            try:
                values = decode(payload)
            except ValueError:
                verdict = s[at + ST_STATUS] = V_BAD_CRC
        stream_account(s, at, verdict, lost)
        return STATUSES[int(verdict)], values

    def poll(self, now_ns: int) -> E2EState:
        """Count the slots that passed without a frame up to ``now_ns``; returns the state."""
        return STATES[int(stream_poll(self._s, self._at, now_ns))]
