"""`acceldrive log inspect|plot|export|synth`: CAN log inspection.

  acceldrive log synth robot.blf --joints 12 --duration 60         # a test log
  acceldrive log inspect robot.blf                                   # text report
  acceldrive log inspect robot.blf --json --max-missed 0            # for CI: exit 1 on any missed deadline
  acceldrive log plot robot.blf -s FbMotion.MotorVel -s MotorTauDis -o vel.png
  acceldrive log export robot.blf -o robot.npz

Exit codes: 0 fine; 1 missed deadlines beyond the threshold; 2 the file
cannot be read or an argument is wrong; 3 (--strict) the file had damage.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time

import numpy as np

from acceldrive.protocol.cli import parse_bit_rate

EXIT_OK, EXIT_DEADLINES, EXIT_INPUT, EXIT_DAMAGED = 0, 1, 2, 3


def _load(args):
    """(ReadResult, FastDecoder, DecodeResult) or an exit code after printing why."""
    from .decode import FastDecoder
    from .logread import LogReadError, read_log

    try:
        decoder = FastDecoder.from_files(args.dbc or [])
    except Exception as exc:
        print(f"log: cannot load DBC: {exc}", file=sys.stderr)
        return EXIT_INPUT
    try:
        res = read_log(args.file, fast=not args.python_can)
    except LogReadError as exc:
        print(f"log: {exc}", file=sys.stderr)
        return EXIT_INPUT
    for p in res.problems[:20]:
        print(f"log: {res.path}: {p}", file=sys.stderr)
    if len(res.problems) > 20:
        print(f"log: {res.path}: ... {len(res.problems) - 20} more problems", file=sys.stderr)
    if res.problems:
        print(f"log: {res.path}: kept the {len(res.frames)} frames that could be read", file=sys.stderr)
    table = res.frames
    if len(table) > 1 and np.any(np.diff(table.t_s) < 0):
        table = table.take(np.argsort(table.t_s, kind="stable"))
        res.frames = table
    dec = decoder.decode(table)
    return res, decoder, dec


def _emit(text: str) -> None:
    """Print; a closed pipe (| head) ends the output quietly."""
    try:
        print(text, flush=True)
    except BrokenPipeError:
        import os

        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())


def _jsonable(o):
    if isinstance(o, dict):
        return {k: _jsonable(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_jsonable(v) for v in o]
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.floating, float)):
        f = float(o)
        return None if math.isnan(f) or math.isinf(f) else f
    return o


def cmd_inspect(args) -> int:
    from .inspect import InspectOptions, analyse, render_text

    t_start = time.perf_counter()
    loaded = _load(args)
    if isinstance(loaded, int):
        return loaded
    res, decoder, dec = loaded
    opts = InspectOptions(bitrate=args.bitrate, data_bitrate=args.data_bitrate, deadline_us=args.deadline_us,
                          window_s=args.window_ms * 1e-3, max_missed=args.max_missed,
                          max_missed_ratio=args.max_missed_ratio, worst_stuffing=not args.no_stuffing)
    rep = analyse(res.frames, dec, decoder, opts)
    rep["file"] = {"path": res.path, "format": res.fmt, "reader": res.reader,
                   "problems": [str(p) for p in res.problems], "complete": res.complete}
    rep["elapsed_s"] = time.perf_counter() - t_start
    if args.json:
        if not args.series:
            for b in rep["busload"]:
                b.pop("series", None)
        _emit(json.dumps(_jsonable(rep), indent=1))
    else:
        _emit(render_text(rep, res.summary()) + f"\n(inspected in {rep['elapsed_s']:.2f} s)")
    if not rep["verdict"]["pass"]:
        return EXIT_DEADLINES
    if args.strict and res.problems:
        return EXIT_DAMAGED
    return EXIT_OK


def cmd_plot(args) -> int:
    from .plot import PlotError, plot_signals

    loaded = _load(args)
    if isinstance(loaded, int):
        return loaded
    res, _, dec = loaded
    nodes = None
    if args.nodes:
        try:
            nodes = {int(x) for x in args.nodes.split(",")}
        except ValueError:
            print(f"plot: --nodes wants comma-separated integers, got {args.nodes!r}", file=sys.stderr)
            return EXIT_INPUT
    t_range = (args.t_from, args.t_to) if args.t_from is not None or args.t_to is not None else None
    if t_range:
        t_range = (t_range[0] if t_range[0] is not None else -math.inf, t_range[1] if t_range[1] is not None else math.inf)
    try:
        n = plot_signals(dec, args.signal, args.output, nodes=nodes, t_range=t_range, title=res.path)
    except PlotError as exc:
        print(f"plot: {exc}", file=sys.stderr)
        return EXIT_INPUT
    print(f"plot: {args.output}: {len(args.signal)} panel(s), {n} line(s)")
    return EXIT_OK


def cmd_export(args) -> int:
    from .export import export_csv, export_npz, export_parquet

    loaded = _load(args)
    if isinstance(loaded, int):
        return loaded
    res, _, dec = loaded
    names = set(args.messages.split(",")) if args.messages else None
    if names:
        unknown = names - set(dec.messages)
        if unknown:
            print(f"export: not in this log: {', '.join(sorted(unknown))} (present: {', '.join(dec.messages)})",
                  file=sys.stderr)
            return EXIT_INPUT
    fmt = args.format or ("npz" if args.output.endswith(".npz") else "csv")
    try:
        if fmt == "npz":
            written = export_npz(res.frames, dec, args.output, names)
        elif fmt == "csv":
            written = export_csv(res.frames, dec, args.output, names)
        else:
            written = export_parquet(res.frames, dec, args.output, names)
    except (RuntimeError, OSError) as exc:
        print(f"export: {exc}", file=sys.stderr)
        return EXIT_INPUT
    n = sum(len(dm) for k, dm in dec.messages.items() if not names or k in names)
    print(f"export: {n} decoded frames of {len(dec.messages if not names else names)} message types -> "
          + ", ".join(written[:6]) + (" ..." if len(written) > 6 else ""))
    return EXIT_OK


def cmd_synth(args) -> int:
    from .synthlog import SynthSpec, synth_robot, write_log

    spec = SynthSpec(joints=args.joints, duration_s=args.duration, fd=args.fd, seed=args.seed)
    if args.faults:
        t0 = spec.t0_s
        spec.drop_feedback = [(spec.first_node + 1, 100), (spec.first_node + 1, 101)]
        spec.late_feedback = [(spec.first_node + 2, 200, 2e-3)]
        spec.crc_errors = [(0, 300)]
        spec.skip_refs = [(0, 400)]
        spec.fault_at = (spec.first_node, t0 + args.duration / 2)
    table = synth_robot(spec)
    write_log(table, args.output)
    print(f"synth: {args.output}: {len(table)} frames, {args.joints} joints, {args.duration:g} s, "
          f"{'CAN FD' if args.fd else 'classic CAN'}")
    return EXIT_OK


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("file", help="log file: .blf, .log (candump -L), .asc, .csv, .trc, .mf4 ... (python-can formats)")
    p.add_argument("--dbc", action="append", metavar="FILE",
                   help="extra DBC to decode non-acceldrive frames (repeatable)")
    p.add_argument("--python-can", action="store_true", help="read with python-can's reader (slow path)")


def register(subparsers) -> None:
    log = subparsers.add_parser("log", help="inspect, plot and export CAN logs",
                                description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = log.add_subparsers(dest="log_command", metavar="ACTION")
    sub.required = True

    p = sub.add_parser("inspect", help="counts, rates, jitter, SYNC latency, E2E, faults, bus load")
    _common(p)
    p.add_argument("--json", action="store_true", help="machine-readable report")
    p.add_argument("--series", action="store_true", help="with --json: include the bus-load series")
    p.add_argument("--bitrate", type=parse_bit_rate, default=1e6, help="nominal bit rate (default 1M)")
    p.add_argument("--data-bitrate", type=parse_bit_rate, default=5e6, help="CAN FD data bit rate (default 5M)")
    p.add_argument("--no-stuffing", action="store_true", help="bus load without stuff bits (lower bound)")
    p.add_argument("--window-ms", type=float, default=100.0, help="bus-load window (default 100 ms)")
    p.add_argument("--deadline-us", type=float, default=None,
                   help="feedback deadline after its SYNC (default: the median SYNC period)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--max-missed", type=int, default=None, help="fail (exit 1) above this many missed deadlines")
    g.add_argument("--max-missed-ratio", type=float, default=1e-3,
                   help="fail (exit 1) above this fraction of missed deadlines (default 0.001)")
    p.add_argument("--strict", action="store_true", help="exit 3 when the file had damage")
    p.set_defaults(func=cmd_inspect)

    p = sub.add_parser("plot", help="signals over time as PNG")
    _common(p)
    p.add_argument("-s", "--signal", action="append", required=True,
                   help="Message.Signal or Signal (repeatable; one panel each)")
    p.add_argument("-o", "--output", required=True, help="PNG file")
    p.add_argument("--nodes", help="only these nodes, e.g. 1,2,3")
    p.add_argument("--from", dest="t_from", type=float, help="start, seconds since log start")
    p.add_argument("--to", dest="t_to", type=float, help="end, seconds since log start")
    p.set_defaults(func=cmd_plot)

    p = sub.add_parser("export", help="decoded signals to CSV (a folder) or NPZ")
    _common(p)
    p.add_argument("-o", "--output", required=True, help="folder for CSV/Parquet, or a .npz file")
    p.add_argument("--format", choices=("csv", "npz", "parquet"), help="default: npz if -o ends in .npz, else csv")
    p.add_argument("--messages", help="only these messages, comma-separated")
    p.set_defaults(func=cmd_export)

    p = sub.add_parser("synth", help="write a synthetic robot log (for trying the tools)")
    p.add_argument("output", help="file to write; the suffix picks the format (.blf, .log, .asc ...)")
    p.add_argument("--joints", type=int, default=12)
    p.add_argument("--duration", type=float, default=10.0, help="seconds")
    p.add_argument("--fd", action="store_true", help="one CAN FD bus (default: classic, 3 joints per bus)")
    p.add_argument("--faults", action="store_true", help="inject a few known faults")
    p.add_argument("--seed", type=int, default=7)
    p.set_defaults(func=cmd_synth)
