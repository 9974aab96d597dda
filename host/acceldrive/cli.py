"""The `acceldrive` command: one entry point, one subcommand per tool.

Each tool module exposes ``register(subparsers)``, which adds its parser and
sets ``func`` (called with the parsed arguments, returns the exit code).
Adding a tool is one line in ``TOOL_MODULES``.
"""

from __future__ import annotations

import argparse
import importlib
import sys

TOOL_MODULES: list[str] = [
    "acceldrive.protocol.cli",  # acceldrive protocol {selfcheck,busload,decode,params}
    "acceldrive.demo",  # acceldrive demo
    "acceldrive.sim.cli",  # acceldrive sim {serve,rigs}
    "acceldrive.experiments.cli",  # acceldrive run {bilateral,conveying,grasp,parallel-link}
    "acceldrive.encoder_replay",  # acceldrive encoder-replay
    "acceldrive.tools.log_cli",  # acceldrive log {inspect,plot,export,synth}
    "acceldrive.gait.cli",  # acceldrive gait {limits,obstacle,shove}
    "acceldrive.tools.flash_cli",  # acceldrive flash {serial,can}
]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="acceldrive",
        description="Acceleration-controlled CAN joint drives: protocol, host, simulator and tools.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name in TOOL_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print("acceldrive: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
