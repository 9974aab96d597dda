"""`acceldrive demo` (= `make demo`), the main job.

Until the simulator's flywheel demo lands this runs the protocol's self-check
and prints the bus-load table for the configurations the README quotes.
"""

from __future__ import annotations

import argparse

from acceldrive.protocol import busload as bl
from acceldrive.protocol.cli import cmd_selfcheck


def run(args: argparse.Namespace) -> int:
    rc = cmd_selfcheck(args)
    print()
    for fd, joints in ((True, 6), (True, 12), (False, 2), (False, 6)):
        cfg = bl.BusConfig(fd=fd, joints=joints)
        print(bl.format_table(cfg, *bl.cycle_load(cfg)))
        print()
    return rc


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("demo", help="the main job, no hardware, no arguments",
                       description="Runs the main job: protocol self-check and bus-load tables.")
    p.set_defaults(func=run)
