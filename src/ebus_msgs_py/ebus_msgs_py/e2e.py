"""End-to-end protection of CAN frames, after the AUTOSAR E2E Profile 1 idea.

Layout used by every frame of ebus.dbc: byte 0 holds the CRC, the low nibble of byte 1 the 4-bit
alive counter. The CRC is CRC-8 SAE J1850 (polynomial 0x1D, initial value 0xFF, final XOR 0xFF;
check value 0x4B over b"123456789") computed over the frame's 16-bit data ID (low byte, then high
byte) followed by payload bytes 1..7. The data ID (DBC attribute ``E2EDataID``) makes a frame that
landed under the wrong CAN ID fail its check.

The receiver side (`E2EChecker`) classifies every received frame, and the absence of frames, so a
consumer never acts on stale, repeated or corrupt data.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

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


def frame_crc(data_id: int, payload: bytes | bytearray) -> int:
    """CRC of one 8-byte frame: data ID (little endian) then bytes 1..7 of the payload."""
    table = _TABLE
    crc = table[CRC8_INIT ^ (data_id & 0xFF)]
    crc = table[crc ^ ((data_id >> 8) & 0xFF)]
    for b in payload[1:]:
        crc = table[crc ^ b]
    return crc ^ CRC8_XOR_OUT


def protect(data_id: int, payload: bytearray, counter: int) -> None:
    """Write ``counter`` (mod 16) and the CRC into ``payload`` in place."""
    payload[1] = (payload[1] & 0xF0) | (counter % COUNTER_MODULO)
    payload[0] = frame_crc(data_id, payload)


class E2EStatus(enum.Enum):
    """Receiver-side verdict on one frame (or on the absence of one)."""

    OK = "ok"
    BAD_CRC = "bad_crc"
    REPEATED = "repeated_counter"
    SKIPPED = "skipped_counter"
    TIMEOUT = "timeout"
    NO_DATA = "no_data"  # nothing received yet

    @property
    def valid(self) -> bool:
        """True when a consumer may act on the data."""
        return self is E2EStatus.OK


@dataclass
class E2EChecker:
    """Checks one frame stream: CRC, alive counter continuity and timeout.

    ``max_counter_gap`` is how many counter steps in one go are still accepted as OK (1 means every
    frame must arrive; 2 tolerates one lost frame). ``timeout_ns`` is how long without a frame makes
    the stream TIMEOUT (DESIGN: three missed cycles).
    """

    data_id: int
    timeout_ns: int
    max_counter_gap: int = 1
    last_counter: int | None = None
    last_rx_ns: int | None = None
    status: E2EStatus = E2EStatus.NO_DATA

    def check(self, payload: bytes | bytearray, now_ns: int) -> E2EStatus:
        """Classify one received frame; updates the stream state and returns the verdict."""
        if len(payload) < 2 or frame_crc(self.data_id, payload) != payload[0]:
            self.status = E2EStatus.BAD_CRC
            return self.status
        counter = payload[1] & 0x0F
        if self.last_counter is None:
            verdict = E2EStatus.OK
        else:
            gap = (counter - self.last_counter) % COUNTER_MODULO
            if gap == 0:
                verdict = E2EStatus.REPEATED
            elif gap > self.max_counter_gap:
                verdict = E2EStatus.SKIPPED
            else:
                verdict = E2EStatus.OK
        if verdict is not E2EStatus.REPEATED:
            self.last_counter = counter
            self.last_rx_ns = now_ns
        self.status = verdict
        return verdict

    def poll(self, now_ns: int) -> E2EStatus:
        """Status of the stream at ``now_ns`` without a new frame (detects timeout)."""
        if self.last_rx_ns is None:
            return E2EStatus.NO_DATA if self.status is E2EStatus.NO_DATA else self.status
        if now_ns - self.last_rx_ns > self.timeout_ns:
            self.status = E2EStatus.TIMEOUT
        return self.status
