"""Time on the wire of each frame, for bus-load figures.

Uses the protocol package's frame-time function when it has one
(``acceldrive.protocol.busload``); otherwise the frame lengths below
(ISO 11898-1 frame fields, no dynamic stuff bits unless ``worst_stuffing``):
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
    try:
        from acceldrive.protocol import busload  # type: ignore
    except Exception:
        return None
    for name in ("frame_time_s", "frame_duration_s", "frame_time"):
        fn = getattr(busload, name, None)
        if callable(fn):
            return fn
    return None


def frame_times_s(table: FrameTable, bitrate: float = 1e6, data_bitrate: float = 5e6,
                  worst_stuffing: bool = False) -> tuple[np.ndarray, str]:
    """Seconds on the wire per frame, and which model gave them."""
    key = (table.length.astype(np.int32) << 8) | (table.flags & (FLAG_FD | FLAG_BRS | FLAG_EXT)).astype(np.int32)
    uniq, inv = np.unique(key, return_inverse=True)
    proto = _protocol_frame_time()
    source = "protocol.busload" if proto else "tools.busbits (ISO 11898-1 field lengths)"
    vals = np.zeros(len(uniq))
    for k, u in enumerate(uniq.tolist()):
        n, f = u >> 8, u & 0xFF
        fd, brs, ext = bool(f & FLAG_FD), bool(f & FLAG_BRS), bool(f & FLAG_EXT)
        v = None
        if proto is not None:
            try:
                v = float(proto(n, fd=fd, brs=brs, extended=ext, bitrate=bitrate, data_bitrate=data_bitrate))
            except TypeError:
                v = None
        if v is None:
            if proto is not None:
                source = "tools.busbits (protocol.busload signature not understood)"
                proto = None
            v = _local_frame_time_s(n, fd, brs, ext, bitrate, data_bitrate, worst_stuffing)
        vals[k] = v
    times = vals[np.asarray(inv).ravel()]
    times[(table.flags & FLAG_RTR) != 0] = (47 / bitrate)
    return times, source
