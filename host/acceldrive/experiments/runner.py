"""Glue between the drive interface and a function set: the controller a DriveInterface calls.

    ctrl = FunctionSetController(fs, breakdown_on_fault=True)
    di = DriveInterface(buses, robot, fault_policy="report")
    di.start(); di.run(ctrl, n)
    ctrl.write_report(folder, di)           # report.json + trace.csv

Each cycle: JointStates (joint side) -> FunctionSet.step(pos, vel, tau_ext = -tau_reac, t, dt, tau_dis)
-> acceleration references.  Fault handling (4.3.4, 4.6.5): with ``breakdown_on_fault``, a
joint the drive interface reports in fault is declared broken down -- its torque-limit
function gets the limit 0 -- so the set reconfigures by priority instead of stopping;
a joint without a torque-limit function cannot be handled that way and raises.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

from acceldrive.drive import JointStates
from acceldrive.functions import FunctionSet, FunctionSetError

__all__ = ["FunctionSetController"]


class FunctionSetController:
    def __init__(self, fs: FunctionSet, *, breakdown_on_fault: bool = True, hooks: list | None = None, trace: bool = True) -> None:
        self.fs = fs
        self.breakdown_on_fault = breakdown_on_fault
        self.hooks = list(hooks or [])  # callables hook(st, controller) run before the step (task shifts, stage switches)
        self.broken: set[int] = set()
        self.trace_rows: list[list[float]] = [] if trace else None  # type: ignore[assignment]

    def __call__(self, st: JointStates) -> np.ndarray:
        if self.breakdown_on_fault:
            for k in np.flatnonzero(st.fault):
                if int(k) not in self.broken:
                    try:
                        self.fs.breakdown(int(k))
                    except FunctionSetError as e:
                        raise FunctionSetError(f"joint {k} is in fault and the set cannot reconfigure: {e}") from None
                    self.broken.add(int(k))
        for h in self.hooks:
            h(st, self)
        f_ext = st.tau_ext_Nm  # external torque on the joints (-tau_reac), the f of the function coordinates
        a = self.fs.step(st.pos_rad, st.vel_rad_s, f_ext, st.t_s, st.dt_s, st.tau_dis_Nm)
        if self.trace_rows is not None:
            self.trace_rows.append([st.cycle, st.t_s, *st.pos_rad, *st.vel_rad_s, *f_ext, *a])
        return a

    def write_report(self, folder: str | Path, di=None, extra: dict | None = None) -> Path:
        out = Path(folder)
        out.mkdir(parents=True, exist_ok=True)
        n = self.fs.n
        names = [j.name for j in di.robot.joints] if di is not None else [f"j{k}" for k in range(n)]
        if self.trace_rows is not None:
            with open(out / "trace.csv", "w", newline="") as fh:
                w = csv.writer(fh)
                w.writerow(["cycle", "t_s"] + [f"{j}_pos_rad" for j in names] + [f"{j}_vel_rad_s" for j in names]
                           + [f"{j}_tau_ext_Nm" for j in names] + [f"{j}_acc_ref_rad_s2" for j in names])
                w.writerows(self.trace_rows)
        rep = {
            "functions": [f.describe() for f in self.fs.functions],
            "selected": self.fs.selected,
            "T": self.fs.T.tolist(),
            "reconfigurations": self.fs.stats.reconfigurations,
            "max_changeover_step": self.fs.stats.max_changeover_step,
            "blocked_limits": self.fs.stats.blocked_limits,
            "events": [vars(e) for e in self.fs.stats.events],
            "broken_joints": sorted(set(self.broken) | set(self.fs.broken_joints)),
        }
        if di is not None:
            rep["loop"] = di.stats.report()
            rep["drives"] = [vars(x) for x in di.info]
        if extra:
            rep.update(extra)
        (out / "report.json").write_text(json.dumps(rep, indent=2, default=str))
        return out
