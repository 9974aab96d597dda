"""Time on the wire of each frame, for bus-load figures.

Default (``worst_stuffing=True``): the protocol package's frame-time function
``acceldrive.protocol.busload.frame_time_s`` (exact stuffing of the known id
and control bits, worst case for the data), for 11-bit frames. For 29-bit
frames, or with ``worst_stuffing=False`` (no stuff bits: the lower bound),
the frame lengths below (ISO 11898-1 frame fields):
  classic, 11-bit id: 47 + 8 n bits (SOF, id, RTR, IDE, r0, DLC, data, CRC 15,
    delimiters, ACK 2, EOF 7, intermission 3); 29-bit id: 67 + 8 n.
    Worst-case stuffing adds floor((34 + 8 n - 1) / 4) (std) or (54 + 8 n - 1) / 4.
  FD: nominal-rate part SOF, id, RRS, IDE, FDF, res, BRS (17 std, 37 ext) plus
    CRC delimiter, ACK 2, EOF 7, intermission 3 (13); data-rate part ESI, DLC 4,
    data 8 n, stuff count 4, CRC 17 (n <= 16) or 21 with its fixed stuff bits
    (CRC length / 4 + 1). Without BRS both parts run at the nominal rate.
Only a few distinct (length, format) pairs occur in a log, so the time is
computed once per pair and mapped onto the frames.
"""

from __future__ import annotations

import functools

import numpy as np

from .frames import FLAG_BRS, FLAG_EXT, FLAG_FD, FLAG_RTR, FrameTable


def _local_frame_time_s(nbytes: int, fd: bool, brs: bool, ext: bool, bitrate: float,
                        data_bitrate: float, worst_stuffing: bool = False) -> float:
    if not fd:
        bits = (67 if ext else 47) + 8 * nbytes
        if worst_stuffing:
            bits += ((54 if ext else 34) + 8 * nbytes - 1) // 4
        return bits / bitrate
    crc = 17 if nbytes <= 16 else 21
    nominal = (37 if ext else 17) + 13
    data = 1 + 4 + 8 * nbytes + 4 + crc + crc // 4 + 1
    if worst_stuffing:
        extra = ((37 if ext else 17) + 5 + 8 * nbytes - 1) // 4
        nominal += min(extra, (37 if ext else 17) // 4)
        data += extra - min(extra, (37 if ext else 17) // 4)
    return nominal / bitrate + data / (data_bitrate if brs else bitrate)


def _protocol_frame_time():
    """acceldrive.protocol.busload.frame_time_s(can_id, length, fd, nominal_bps, data_bps, brs), cached."""
    try:
        from acceldrive.protocol.busload import frame_time_s  # type: ignore
    except Exception:
        return None
    return functools.lru_cache(maxsize=65536)(frame_time_s)


def frame_times_s(table: FrameTable, bitrate: float = 1e6, data_bitrate: float = 5e6,
                  worst_stuffing: bool = True) -> tuple[np.ndarray, str]:
    """Seconds on the wire per frame, and which model gave them."""
    proto = _PROTO_FT if worst_stuffing else None
    # the protocol's model stuffs the known id bits exactly, so the id is part of the key
    ident = table.arb_id.astype(np.int64) if proto else np.zeros(len(table), np.int64)
    f3 = (((table.flags & FLAG_FD) != 0).astype(np.int64) | (((table.flags & FLAG_BRS) != 0) << 1)
          | (((table.flags & FLAG_EXT) != 0) << 2))
    key = ident * 520 + table.length.astype(np.int64) * 8 + f3  # 65 lengths x 8 flag sets per id
    if len(key) and not (f3 & 4).any() and int(ident.max()) < 2048:  # 11-bit ids: count, do not sort
        present = np.flatnonzero(np.bincount(key))
        lut = np.zeros(int(present[-1]) + 1, np.int64)
        lut[present] = np.arange(len(present))
        uniq, inv = present, lut[key]
    else:
        uniq, inv = np.unique(key, return_inverse=True)
    source = ("protocol.busload worst-case stuffing" if proto else
              "ISO 11898-1 field lengths" + (", worst-case stuffing" if worst_stuffing else ", no stuff bits"))
    vals = np.zeros(len(uniq))
    for k, u in enumerate(uniq.tolist()):
        cid, n, f = u // 520, (u % 520) // 8, u % 8
        fd, brs, ext = bool(f & 1), bool(f & 2), bool(f & 4)
        if proto is not None and not ext and (fd or n <= 8):
            vals[k] = float(proto(cid, n, fd, bitrate, data_bitrate, brs))
        else:
            vals[k] = _local_frame_time_s(n, fd, brs, ext, bitrate, data_bitrate, worst_stuffing)
    times = vals[np.asarray(inv).ravel()]
    times[(table.flags & FLAG_RTR) != 0] = (47 / bitrate)
    return times, source


_PROTO_FT = _protocol_frame_time()
