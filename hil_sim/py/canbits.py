"""Bit-level length of a CAN frame on the wire (ISO 11898-1), classic and FD.

What a real bus spends on a frame is its bit count times the bit time; the bit
count depends on the identifier and data through bit stuffing. This module
computes it two ways:

* ``actual``: the frame's real bit sequence is built and stuffed. A stuff bit of
  opposite level follows every run of five equal bits (the stuff bit itself
  starts the next run).
  - Classic base frame: stuffed region SOF, ID(11), RTR, IDE, r0, DLC(4),
    data(8n), CRC(15), where CRC-15 (x^15+x^14+x^10+x^8+x^7+x^4+x^3+1, 0x4599,
    init 0) runs over SOF..data unstuffed. A stuff bit due right after the last
    CRC bit is sent (the CRC delimiter is not stuffed). Unstuffed length
    47 + 8n bits including ACK, EOF(7) and the 3-bit intermission.
  - FD base frame: dynamic stuffing over SOF, ID(11), RRS, IDE, FDF, res, BRS,
    ESI, DLC(4), data(8n). The stuff-count field (4 bits) and CRC (17 bits for
    n <= 16, 21 above) carry fixed stuff bits instead: one before the stuff
    count and one after every 4 further bits (6 for CRC-17, 7 for CRC-21), so
    the frame length does not depend on the CRC value and the CRC need not be
    computed. A dynamic stuff bit due after the last data bit is not sent (the
    fixed stuff bit takes its place); this is how we read ISO 11898-1:2015
    10.5, stated here because it changes a length by one bit.
  - Bit-rate switch: SOF..BRS (17 bits plus their stuff bits) and CRC
    delimiter, ACK, ACK delimiter, EOF, intermission (13 bits) go at the
    nominal rate; ESI through the last CRC bit at the data rate (the same
    phase split as acceldrive.protocol.busload).
* ``worst``: the worst case of acceldrive.protocol.busload (the one
  definition of the bus-load model: known id bits stuffed exactly, data and
  classic CRC bits adversarial), so the simulator and the bus-load table agree.

Times are integer nanoseconds so bus schedules are exact and repeatable.
Speed: stuffing runs byte-wise over a table of (run state, byte) transitions;
headers are cached per (id, DLC, format).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from functools import lru_cache

from acceldrive.protocol import busload

FD_LENGTHS: tuple[int, ...] = (0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64)

CLASSIC_FIXED_BITS: int = 47  # classic base frame bits besides data, without stuffing
CRC15_POLY: int = 0x4599
# CRC delimiter, ACK slot, ACK delimiter, EOF(7), intermission(3): nominal rate
FD_TAIL_NOMINAL_BITS: int = 13


class Stuffing(enum.Enum):
    """How stuff bits are counted."""

    ACTUAL = "actual"
    WORST = "worst"


def dlc_for_length(length_bytes: int, fd: bool) -> int:
    """DLC code carrying at least ``length_bytes`` (FD rounds up to the next size)."""
    if length_bytes < 0 or length_bytes > (64 if fd else 8):
        raise ValueError(f"frame data length {length_bytes} B is not possible on {'CAN FD' if fd else 'classic CAN'}")
    if length_bytes <= 8:
        return length_bytes
    for code, size in enumerate(FD_LENGTHS):
        if size >= length_bytes:
            return code
    raise AssertionError("unreachable")


# ---- stuffing state machine -------------------------------------------------
# state = (level of the last bit on the wire, length of its run 0..4); a run that
# reaches 5 is closed by a stuff bit at once, which leaves (opposite level, 1).
# Bus idle before SOF is (recessive, 0).
_IDLE: tuple[int, int] = (1, 0)


def _stuff_bits(state: tuple[int, int], bits: int, nbits: int) -> tuple[int, tuple[int, int], bool]:
    """Stuff ``nbits`` bits (MSB first) from ``state``.

    Returns (stuff bits inserted, new state, whether a stuff bit followed the last bit).
    """
    level, run = state
    inserted = 0
    last_stuffed = False
    for i in range(nbits - 1, -1, -1):
        b = (bits >> i) & 1
        if b == level:
            run += 1
        else:
            level, run = b, 1
        last_stuffed = run == 5
        if last_stuffed:
            inserted += 1
            level, run = 1 - level, 1
    return inserted, (level, run), last_stuffed


@lru_cache(maxsize=None)
def _byte_table() -> dict[tuple[tuple[int, int], int], tuple[int, tuple[int, int], bool]]:
    return {((level, run), value): _stuff_bits((level, run), value, 8)
            for level in (0, 1) for run in range(0, 5) for value in range(256)}


def _state_code(state: tuple[int, int]) -> int:
    return state[0] * 5 + state[1]


@lru_cache(maxsize=None)
def _flat_table() -> tuple[list[int], list[int], list[bool]]:
    """The byte table as flat lists indexed by state_code * 256 + byte (the per-frame hot path)."""
    k_out, st_out, last_out = [0] * 2560, [0] * 2560, [False] * 2560
    for (state, value), (k, new, last) in _byte_table().items():
        i = _state_code(state) * 256 + value
        k_out[i], st_out[i], last_out[i] = k, _state_code(new), last
    return k_out, st_out, last_out


_stuff_c = None  # plant.StuffC once loaded (build/libacceldrive_sim.so), else False


def _stuff_bytes(state: tuple[int, int], data: bytes) -> tuple[int, tuple[int, int], bool]:
    global _stuff_c
    if _stuff_c is None:
        try:
            from acceldrive.sim.plant import StuffC, available
            _stuff_c = StuffC() if available() else False
        except (ImportError, OSError):
            _stuff_c = False
    if _stuff_c:
        k, code, last = _stuff_c(state[0] * 5 + state[1], data if type(data) is bytes else bytes(data))
        return k, (code // 5, code % 5), last
    return _stuff_bytes_py(state, data)


def _stuff_bytes_py(state: tuple[int, int], data: bytes) -> tuple[int, tuple[int, int], bool]:
    ks, sts, lasts = _flat_table()
    code = _state_code(state)
    total = 0
    last = False
    for value in data:
        i = code * 256 + value
        total += ks[i]
        last = lasts[i]
        code = sts[i]
    return total, (code // 5, code % 5), last


def _crc15_bits(crc: int, bits: int, nbits: int) -> int:
    """CRC-15 register after feeding ``nbits`` bits MSB first (ISO 11898-1 10.4.2.6)."""
    for i in range(nbits - 1, -1, -1):
        nxt = ((bits >> i) & 1) ^ ((crc >> 14) & 1)
        crc = (crc << 1) & 0x7FFF
        if nxt:
            crc ^= CRC15_POLY
    return crc


@lru_cache(maxsize=None)
def _crc15_table() -> tuple[int, ...]:
    # Byte-wise form of the same register: crc' = T[(crc >> 7) ^ byte] ^ (crc << 8).
    return tuple(_crc15_bits(index << 7, 0, 8) for index in range(256))


def _crc15_byte(crc: int, value: int) -> int:
    return _crc15_table()[((crc >> 7) ^ value) & 0xFF] ^ ((crc << 8) & 0x7FFF)


@dataclass(frozen=True)
class FrameBits:
    """Bits of one frame on the wire, by phase."""

    nominal_bits: int  # bits sent at the nominal (arbitration) rate
    data_bits: int  # bits sent at the data rate (FD with BRS; 0 otherwise)
    stuff_bits: int  # stuff bits included above (dynamic plus FD fixed)

    @property
    def total_bits(self) -> int:
        return self.nominal_bits + self.data_bits

    def duration_ns(self, nominal_bit_ns: int, data_bit_ns: int) -> int:
        return self.nominal_bits * nominal_bit_ns + self.data_bits * data_bit_ns


@lru_cache(maxsize=4096)
def _classic_header(can_id: int, dlc: int) -> tuple[int, tuple[int, int], int]:
    # SOF(0) ID(11) RTR(0) IDE(0) r0(0) DLC(4): 19 bits
    header = (can_id & 0x7FF) << 7 | (dlc & 0xF)
    stuff, state, _ = _stuff_bits(_IDLE, header, 19)
    return stuff, state, _crc15_bits(0, header, 19)


@lru_cache(maxsize=4096)
def _fd_header(can_id: int, dlc: int, brs: bool) -> tuple[int, int, tuple[int, int], bool]:
    # arbitration phase: SOF(0) ID(11) RRS(0) IDE(0) FDF(1) res(0) BRS = 17 bits
    arb = (can_id & 0x7FF) << 5 | 0b00100 | (1 if brs else 0)
    stuff_arb, state, _ = _stuff_bits(_IDLE, arb, 17)
    # data phase header: ESI(0) DLC(4)
    stuff_hdr, state, last = _stuff_bits(state, dlc & 0xF, 5)
    return stuff_arb, stuff_hdr, state, last


def fd_actual_bits(can_id: int, data: bytes, brs: bool) -> tuple[int, int]:
    """(nominal bits, data-rate bits) of an FD frame with actual stuffing: ``frame_bits`` without the
    FrameBits object (the bus model's per-frame path; tests/sim/test_bus_timing.py compares them)."""
    n = len(data)
    dlc = n if n <= 8 else dlc_for_length(n, True)
    size = FD_LENGTHS[dlc]
    stuff_arb, stuff_data, state, last = _fd_header(can_id, dlc, brs)
    if size:
        k, state, last = _stuff_bytes(state, data if size == n else bytes(data) + bytes(size - n))
        stuff_data += k
    if last:
        stuff_data -= 1
    nominal = 17 + stuff_arb + FD_TAIL_NOMINAL_BITS
    data_phase = 5 + 8 * size + stuff_data + 4 + (17 if size <= 16 else 21) + (6 if size <= 16 else 7)
    return (nominal, data_phase) if brs else (nominal + data_phase, 0)


def frame_bits(can_id: int, data: bytes, fd: bool = False, brs: bool = True,
               stuffing: Stuffing = Stuffing.ACTUAL) -> FrameBits:
    """Bits on the wire of a base-format (11-bit id) data frame.

    FD frames whose length is not a DLC size are padded with zero bytes to the
    next size, as an FD controller does.
    """
    n = len(data)
    dlc = dlc_for_length(n, fd)
    if stuffing is Stuffing.WORST:
        return _worst_bits(can_id, n, fd, brs)
    if fd:
        size = FD_LENGTHS[dlc]
        crc_bits = 17 if size <= 16 else 21
        fixed = 6 if size <= 16 else 7
        stuff_arb, stuff_data, state, last_hdr = _fd_header(can_id, dlc, brs)
        if size:
            k, state, last = _stuff_bytes(state, bytes(data) + bytes(size - n))
            stuff_data += k
        else:
            last = last_hdr
        if last:
            stuff_data -= 1  # replaced by the fixed stuff bit before the stuff count
        nominal = 17 + stuff_arb + FD_TAIL_NOMINAL_BITS
        data_phase = 5 + 8 * size + stuff_data + 4 + crc_bits + fixed
        stuff_total = stuff_arb + stuff_data + fixed
        if brs:
            return FrameBits(nominal, data_phase, stuff_total)
        return FrameBits(nominal + data_phase, 0, stuff_total)
    stuff, state, crc = _classic_header(can_id, dlc)
    k, state, _ = _stuff_bytes(state, data)
    stuff += k
    table15 = _crc15_table()
    for value in data:
        crc = table15[((crc >> 7) ^ value) & 0xFF] ^ ((crc << 8) & 0x7FFF)
    k, state, _ = _stuff_bits(state, crc, 15)
    stuff += k
    return FrameBits(CLASSIC_FIXED_BITS + 8 * n + stuff, 0, stuff)


@lru_cache(maxsize=4096)
def _worst_bits(can_id: int, n: int, fd: bool, brs: bool) -> FrameBits:
    # One definition of the worst case: the protocol package's bus-load model.
    if fd:
        ft = busload.fd_frame_bits(can_id, n, brs)
        size = FD_LENGTHS[dlc_for_length(n, True)]
        unstuffed = 17 + FD_TAIL_NOMINAL_BITS + 5 + 8 * size + 4 + (17 if size <= 16 else 21)
    else:
        ft = busload.classic_frame_bits(can_id, n)
        unstuffed = CLASSIC_FIXED_BITS + 8 * n
    return FrameBits(ft.nominal_bits, ft.data_bits, ft.nominal_bits + ft.data_bits - unstuffed)


def reference_stuff_bits(bits: list[int]) -> int:
    """Stuff bits of an explicit bit list, one bit at a time (for tests)."""
    level, run, inserted = 1, 0, 0
    for b in bits:
        if b == level:
            run += 1
        else:
            level, run = b, 1
        if run == 5:
            inserted += 1
            level, run = 1 - level, 1
    return inserted


def frame_duration_ns(can_id: int, data: bytes, fd: bool, brs: bool, nominal_bps: int, data_bps: int,
                      stuffing: Stuffing = Stuffing.ACTUAL) -> int:
    """Time the frame occupies the bus, in ns (including the 3-bit intermission)."""
    bits = frame_bits(can_id, data, fd=fd, brs=brs, stuffing=stuffing)
    return bits.duration_ns(bit_time_ns(nominal_bps), bit_time_ns(data_bps))


def bit_time_ns(bps: int) -> int:
    if bps <= 0 or 1_000_000_000 % bps:
        raise ValueError(f"bit rate {bps} bit/s must divide 1e9 ns exactly (e.g. 500000, 1000000, 2000000, 5000000)")
    return 1_000_000_000 // bps
