"""Bus load of one host cycle from exact frame bit lengths with worst-case bit stuffing.

Frame layouts (ISO 11898-1:2015), 11-bit identifiers:
  classic:  SOF, ID[11], RTR, IDE, r0, DLC[4], DATA[8n], CRC[15] are stuffed;
            then CRC delimiter, ACK slot, ACK delimiter, EOF[7] and the 3-bit
            intermission, unstuffed.
  CAN FD:   SOF, ID[11], RRS, IDE, FDF, res, BRS at the nominal rate; ESI,
            DLC[4], DATA[8n] at the data rate (with bit-rate switch), all
            dynamically stuffed; then the stuff-bit count (4 bits) and CRC
            (17 bits up to 16 data bytes, 21 above) with fixed stuff bits
            (one before the stuff count and one after every 4 bits: 6 for
            CRC-17, 7 for CRC-21) at the data rate; CRC delimiter, ACK, ACK
            delimiter, EOF[7] and intermission at the nominal rate.
Worst case: the identifier and control bits are known, so their stuffing is
exact; every data bit (and the classic CRC) is chosen adversarially. The
maximum number of stuff bits is found by dynamic programming over the run
state (bit value, run length), which for free bits reproduces the textbook
bound floor((g - 1) / 4) and is smaller when the known bits break runs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

FD_DLC_LENGTHS = (0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64)


def fd_dlc(length: int) -> int:
    for code, n in enumerate(FD_DLC_LENGTHS):
        if n >= length:
            return code
    raise ValueError(f"{length} bytes exceed CAN FD's 64")


def _max_stuff_bits(bits: Sequence[int | None], phase_split: int) -> tuple[int, int]:
    """Maximum stuff bits over the free bits (None) of a stuffed bit sequence.

    Returns (stuff bits inserted at or before index phase_split - 1, stuff
    bits after), for the worst case of the total. A stuff bit follows five
    equal bits, has the opposite value and starts the next run."""
    NEG = -10**9
    # state: (last bit, run length 1..5) -> (total, nominal-part) best by total
    states: dict[tuple[int, int], tuple[int, int]] = {}
    for i, b in enumerate(bits):
        choices = (0, 1) if b is None else (b,)
        new: dict[tuple[int, int], tuple[int, int]] = {}
        for v in choices:
            if i == 0:
                cands = [((v, 1), (0, 0))]
            else:
                cands = []
                for (last, run), (tot, nom) in states.items():
                    run2 = run + 1 if v == last else 1
                    cands.append(((v, run2), (tot, nom)))
            for (v2, run2), (tot, nom) in cands:
                if run2 == 5:
                    # stuff bit of value 1 - v2 after this bit
                    key = (1 - v2, 1)
                    val = (tot + 1, nom + (1 if i < phase_split else 0))
                else:
                    key = (v2, run2)
                    val = (tot, nom)
                if new.get(key, (NEG, 0))[0] < val[0]:
                    new[key] = val
        states = new
    tot, nom = max(states.values())
    return nom, tot - nom


def _bits(value: int, width: int) -> list[int]:
    return [(value >> (width - 1 - k)) & 1 for k in range(width)]


@dataclass(frozen=True)
class FrameTime:
    nominal_bits: int
    data_bits: int

    def seconds(self, nominal_bps: float, data_bps: float) -> float:
        return self.nominal_bits / nominal_bps + self.data_bits / data_bps


def classic_frame_bits(can_id: int, length: int) -> FrameTime:
    if not 0 <= length <= 8:
        raise ValueError(f"classic frame of {length} bytes")
    head = [0] + _bits(can_id, 11) + [0, 0, 0] + _bits(length, 4)
    stuffed = head + [None] * (8 * length + 15)
    s, _ = _max_stuff_bits(stuffed, len(stuffed))
    return FrameTime(len(stuffed) + s + 10 + 3, 0)


def fd_frame_bits(can_id: int, length: int, brs: bool = True) -> FrameTime:
    dlc = fd_dlc(length)
    n = FD_DLC_LENGTHS[dlc]
    arb = [0] + _bits(can_id, 11) + [0, 0, 1, 0, 1 if brs else 0]  # SOF ID RRS IDE FDF res BRS
    ctrl = [0] + _bits(dlc, 4)  # ESI (error active) DLC
    stuffed = arb + ctrl + [None] * (8 * n)
    s_nom, s_dat = _max_stuff_bits(stuffed, len(arb))
    crc = 17 if n <= 16 else 21
    fixed = 6 if crc == 17 else 7
    tail_nominal = 1 + 1 + 1 + 7 + 3  # CRC delimiter, ACK, ACK delimiter, EOF, intermission
    nominal = len(arb) + s_nom + tail_nominal
    data = len(ctrl) + 8 * n + s_dat + 4 + crc + fixed
    if not brs:
        return FrameTime(nominal + data, 0)
    return FrameTime(nominal, data)


def frame_time_s(can_id: int, length: int, fd: bool, nominal_bps: float, data_bps: float,
                 brs: bool = True) -> float:
    ft = fd_frame_bits(can_id, length, brs) if fd else classic_frame_bits(can_id, length)
    return ft.seconds(nominal_bps, data_bps)


@dataclass(frozen=True)
class BusConfig:
    fd: bool
    nominal_bps: float = 1e6
    data_bps: float = 5e6
    joints: int = 6
    rate_hz: float = 1000.0
    heartbeat_hz: float = 10.0
    first_node: int = 1
    force_sensors: int = 0  # SensForce boards (nodes 20..), one frame per cycle each
    imus: int = 0           # SensImu boards, one frame per cycle each
    first_sensor_node: int = 20


@dataclass
class LoadRow:
    message: str
    frames_per_cycle: float
    bytes: int
    bits_nominal: int
    bits_data: int
    time_us: float  # all frames of this row in one cycle


def cycle_load(cfg: BusConfig, proto=None) -> tuple[list[LoadRow], float, float]:
    """(rows, busy time per cycle in us, load fraction) for one host cycle."""
    from .codec import Protocol
    proto = proto or Protocol()
    rows: list[LoadRow] = []

    def add(name: str, node: int, count: float, fd: bool) -> None:
        cid = proto.frame_id(name, node)
        n = proto.length(name)
        ft = fd_frame_bits(cid, n) if fd else classic_frame_bits(cid, n)
        t = ft.seconds(cfg.nominal_bps, cfg.data_bps) * 1e6
        for r in rows:
            if r.message == name and r.bits_nominal == ft.nominal_bits and r.bits_data == ft.data_bits:
                r.frames_per_cycle += count
                r.time_us += t * count
                return
        rows.append(LoadRow(name, count, n, ft.nominal_bits, ft.data_bits, t * count))

    nodes = [cfg.first_node + j for j in range(cfg.joints)]
    add("Sync", 0, 1, cfg.fd)
    remaining, group = cfg.joints, 0
    while remaining > 0:
        form = proto.smallest_ref_form(min(remaining, 31 if cfg.fd else 3), cfg.fd)
        take = min(remaining, proto.ref_slots(form))
        add(form, group, 1, cfg.fd)
        remaining -= take
        group += 1
    for node in nodes:
        if cfg.fd:
            add("FbFd", node, 1, True)
        else:
            add("FbMotion", node, 1, False)
            add("FbTorque", node, 1, False)
    sensor_nodes = iter(range(cfg.first_sensor_node, 32))
    for _ in range(cfg.force_sensors):
        add("SensForce", next(sensor_nodes), 1, cfg.fd)
    for _ in range(cfg.imus):
        add("SensImu", next(sensor_nodes), 1, cfg.fd)
    hb_share = cfg.heartbeat_hz / cfg.rate_hz
    for node in nodes:
        add("Heartbeat", node, hb_share, cfg.fd)
        add("Identity", node, 1.0 / cfg.rate_hz, cfg.fd)
    busy_us = sum(r.time_us for r in rows)
    cycle_us = 1e6 / cfg.rate_hz
    return rows, busy_us, busy_us / cycle_us


def format_table(cfg: BusConfig, rows: list[LoadRow], busy_us: float, load: float) -> str:
    kind = (f"CAN FD {cfg.nominal_bps / 1e6:g}/{cfg.data_bps / 1e6:g} Mbit/s" if cfg.fd
            else f"classic CAN {cfg.nominal_bps / 1e6:g} Mbit/s")
    sensors = (f", {cfg.force_sensors} force + {cfg.imus} IMU sensor boards"
               if cfg.force_sensors or cfg.imus else "")
    out = [f"bus: {kind}, {cfg.joints} joints{sensors}, {cfg.rate_hz:g} Hz cycle "
           f"({1e6 / cfg.rate_hz:.0f} us), worst-case bit stuffing",
           f"{'message':<12}{'frames/cycle':>13}{'bytes':>7}{'bits nom':>10}{'bits data':>10}{'us/cycle':>10}"]
    for r in rows:
        out.append(f"{r.message:<12}{r.frames_per_cycle:>13.3f}{r.bytes:>7}{r.bits_nominal:>10}"
                   f"{r.bits_data:>10}{r.time_us:>10.1f}")
    out.append(f"{'total':<12}{'':>13}{'':>7}{'':>10}{'':>10}{busy_us:>10.1f}")
    out.append(f"load: {100 * load:.1f} %  ({'fits' if load <= 1 else 'DOES NOT FIT'} its cycle)")
    return "\n".join(out)


def max_joints(fd: bool, nominal_bps: float, data_bps: float, rate_hz: float, max_load: float) -> int:
    best = 0
    for j in range(1, 32):
        _, _, load = cycle_load(BusConfig(fd, nominal_bps, data_bps, j, rate_hz))
        if load <= max_load:
            best = j
    return best


def textbook_classic_bits(length: int) -> int:
    """Davis et al. worst case for an 11-bit classic frame: 8n + 47 + floor((34 + 8n - 1) / 4)."""
    return 8 * length + 47 + math.floor((34 + 8 * length - 1) / 4)
