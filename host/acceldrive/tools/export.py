"""Decoded signals out of a log: CSV (one file per message) and NPZ (one file).

Columns / arrays per message: t_s (absolute seconds), channel (the log's
channel name), node (node or group; the full id for messages of extra DBCs),
then every signal in physical units (integers where the DBC scaling is integral).
NPZ keys are "<Message>/<column>". Parquet is written when pyarrow is importable
(it is not a dependency of the project).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .decode import DecodeResult
from .frames import FrameTable


def _columns(table: FrameTable, dm) -> dict:
    chans = np.asarray([str(c) for c in table.channels] or ["0"])
    cols = {"t_s": dm.t_s, "channel": chans[dm.channel] if len(chans) > 1 else np.full(len(dm), chans[0]),
            "node": dm.node}
    cols.update(dm.signals)
    return cols


def export_npz(table: FrameTable, dec: DecodeResult, path: str | Path, names=None) -> list[str]:
    arrays = {}
    for name, dm in dec.messages.items():
        if names and name not in names:
            continue
        for col, arr in _columns(table, dm).items():
            arrays[f"{name}/{col}"] = np.asarray(arr)
    np.savez_compressed(str(path), **arrays)
    return [str(path)]


def export_csv(table: FrameTable, dec: DecodeResult, outdir: str | Path, names=None) -> list[str]:
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for name, dm in dec.messages.items():
        if names and name not in names:
            continue
        cols = _columns(table, dm)
        fmts = []
        for k, a in cols.items():
            a = np.asarray(a)
            fmts.append("%.6f" if k == "t_s" else "%s" if a.dtype.kind in "US" else "%d" if a.dtype.kind in "iu" else "%.10g")
        p = out / f"{name}.csv"
        stacked = np.empty((len(dm), len(cols)), dtype=object)
        for j, a in enumerate(cols.values()):
            stacked[:, j] = a
        with open(p, "w") as f:
            f.write(",".join(cols) + "\n")
            np.savetxt(f, stacked, fmt=fmts, delimiter=",")
        written.append(str(p))
    return written


def export_parquet(table: FrameTable, dec: DecodeResult, outdir: str | Path, names=None) -> list[str]:
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise RuntimeError("Parquet needs pyarrow, which is not installed; use --format npz or csv") from None
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for name, dm in dec.messages.items():
        if names and name not in names:
            continue
        p = out / f"{name}.parquet"
        pq.write_table(pa.table({k: np.asarray(v) for k, v in _columns(table, dm).items()}), str(p))
        written.append(str(p))
    return written
