"""Glue between the drive interface and a function set: the controller a DriveInterface calls.

    ctrl = FunctionSetController(fs, breakdown_on_fault=True)
    di = DriveInterface(buses, robot, fault_policy="report")
    di.start(); di.run(ctrl, n)
    with Report(folder, "title") as rep:
        ctrl.fill_report(rep, di)           # trace.csv, tables, plots, summary.json (acceldrive.report)

Each cycle: JointStates (joint side) -> FunctionSet.step(pos, vel, tau_ext = -tau_reac, t, dt, tau_dis)
-> acceleration references.  Fault handling (4.3.4, 4.6.5): with ``breakdown_on_fault``, a
joint the drive interface reports in fault is declared broken down -- its torque-limit
function gets the limit 0 -- so the set reconfigures by priority instead of stopping;
a joint without a torque-limit function cannot be handled that way and raises.
"""

from __future__ import annotations

import csv

import numpy as np

from acceldrive.drive import JointStates
from acceldrive.functions import FunctionSet, FunctionSetError
from acceldrive.report import Report

__all__ = ["FunctionSetController"]


class FunctionSetController:
    def __init__(self, fs: FunctionSet, *, breakdown_on_fault: bool = True, hooks: list | None = None, trace: bool = True) -> None:
        self.fs = fs
        self.breakdown_on_fault = breakdown_on_fault
        self.hooks = list(hooks or [])  # callables hook(st, controller) run before the step (task shifts, stage switches)
        self.broken: set[int] = set()
        self.trace_rows: list[list[float]] = [] if trace else None  # type: ignore[assignment]
        self.phase_log: list[tuple[float, tuple[str, ...], list]] = []  # (host time, selected functions, T) at each change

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
        self._log_phase(st.t_s)
        if self.trace_rows is not None:
            self.trace_rows.append([st.cycle, st.t_s, *st.pos_rad, *st.vel_rad_s, *f_ext, *a])
        return a

    def _log_phase(self, t_s: float) -> None:
        sel = tuple(self.fs.selected)
        if not self.phase_log or self.phase_log[-1][1] != sel:
            self.phase_log.append((t_s, sel, self.fs.T.tolist()))

    def fill_report(self, rep: Report, di=None, extra: dict | None = None, joint_names: list[str] | None = None) -> Report:
        """Put the run into a report folder (acceldrive.report): trace.csv, tables, plots, summary data.

        ``joint_names``: the columns' joint names (default: the DriveInterface's robot, else j0, j1, ...)."""
        n = self.fs.n
        if joint_names is not None:
            names = list(joint_names)
        else:
            names = [j.name for j in di.robot.joints] if di is not None else [f"j{k}" for k in range(n)]
        rep.section("Function set")
        rep.table("Functions (final activity)", ["name", "type", "priority", "layer", "activity"],
                  [[d["name"], d["type"], d["priority"], d["layer"], d["activity"]] for d in (f.describe() for f in self.fs.functions)],
                  key="functions")
        rep.table("Configurations (T phases)", ["from host t [s]", "functions by priority", "T rows"],
                  [[t, ", ".join(sel), str(T)] for t, sel, T in self.phase_log], key="phases")
        ev = self.fs.stats.events
        if ev:
            rep.table("Events", list(vars(ev[0])), [list(vars(e).values()) for e in ev], key="events")
        rep.merit("reconfigurations", self.fs.stats.reconfigurations)
        rep.merit("max_changeover_step_rad_s2", self.fs.stats.max_changeover_step)
        rep.data.update({"functions": [f.describe() for f in self.fs.functions], "events": [vars(e) for e in ev],
                         "selected": self.fs.selected, "T": self.fs.T.tolist(), "blocked_limits": self.fs.stats.blocked_limits,
                         "broken_joints": sorted(set(self.broken) | set(self.fs.broken_joints))})
        if di is not None:
            loop = di.stats.report()
            rep.section("Host loop")
            rep.table("Loop statistics", ["cycles", "late", "missing", "overruns", "mean cycle [us]"],
                      [[loop["cycles"], loop["late"], loop["missing"], loop["overruns"], loop["cycle_time_mean_us"]]], key="loop")
            for k in ("cycles", "late", "missing", "overruns"):
                rep.merit(k, loop[k])
            rep.data.update({"loop": loop, "drives": [vars(x) for x in di.info]})
        if extra:
            rep.data.update(extra)
        if self.trace_rows:
            tr = np.array(self.trace_rows)
            with open(rep.path("trace.csv"), "w", newline="") as fh:
                w = csv.writer(fh)
                w.writerow(["cycle", "t_s"] + [f"{j}_pos_rad" for j in names] + [f"{j}_vel_rad_s" for j in names]
                           + [f"{j}_tau_ext_Nm" for j in names] + [f"{j}_acc_ref_rad_s2" for j in names])
                w.writerows(self.trace_rows)
            t = tr[:, 1]
            cols = {"position [rad or m]": (2, "positions.png"), "external force [N.m or N]": (2 + 2 * n, "forces.png"),
                    "acceleration reference [rad/s^2 or m/s^2]": (2 + 3 * n, "acc_refs.png")}
            for ylabel, (c0, fname) in cols.items():
                rep.plot(fname, t, {j: tr[:, c0 + k] for k, j in enumerate(names)}, ylabel, f"per joint, {rep.title}")
            if self.phase_log:
                starts = np.array([p[0] for p in self.phase_log])
                idx = np.searchsorted(starts, t, side="right") - 1
                rep.plot("phases.png", t, {"configuration (row of the phases table)": np.maximum(idx, 0).astype(float)},
                         "configuration", "T phases")
        return rep
