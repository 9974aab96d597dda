"""E2E protection of acceleration references, in the spirit of AUTOSAR E2E profile 1.

CRC-8 SAE J1850 (polynomial 0x1D, initial value 0xFF, final xor 0xFF; check
value of b"123456789" is 0x4B) over a 16-bit data id, low byte then high byte,
followed by the frame's bytes 1..len-1 (byte 0 holds the CRC). The data id is
the 11-bit CAN identifier, so a frame delivered under the wrong id or group
fails its CRC. The alive counter (low nibble of byte 1) runs 0..14 and wraps;
15 is never sent. The C twin is protocol/c/ad_protocol.c.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

COUNTER_MODULO = 15


def _make_table() -> list[int]:
    table = []
    for byte in range(256):
        crc = byte
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1D) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
        table.append(crc)
    return table


_TABLE = _make_table()


def crc8_j1850(data: bytes, init: int = 0xFF, xorout: int = 0xFF) -> int:
    crc = init
    for b in data:
        crc = _TABLE[crc ^ b]
    return crc ^ xorout


def e2e_crc(can_id: int, frame: bytes) -> int:
    """CRC of a reference frame as the drive checks it (frame[0] is excluded)."""
    return crc8_j1850(bytes((can_id & 0xFF, (can_id >> 8) & 0xFF)) + bytes(frame[1:]))


class SeqStatus(enum.Enum):
    OK = "ok"
    REPEATED = "repeated"
    SKIPPED = "skipped"
    INVALID = "invalid"


@dataclass
class E2eSequence:
    """Receiver's view of one sender's alive counter; same rules as ad_seq_check()."""

    max_delta: int = 1
    last: int | None = None

    def check(self, counter: int) -> tuple[SeqStatus, int]:
        """Returns (status, frames lost). Repeated leaves the state; skipped re-synchronises."""
        if not 0 <= counter < COUNTER_MODULO:
            return SeqStatus.INVALID, 0
        if self.last is None:
            self.last = counter
            return SeqStatus.OK, 0
        delta = (counter - self.last) % COUNTER_MODULO
        if delta == 0:
            return SeqStatus.REPEATED, 0
        self.last = counter
        if delta > max(1, self.max_delta):
            return SeqStatus.SKIPPED, delta - 1
        return SeqStatus.OK, delta - 1
