"""Closed loop on the simulator: the bilateral rig (hil_sim/rigs/bilateral.toml) under stages 1 and 2.

Everything goes through CAN frames: DriveInterface (start-up, cyclic loop) + the function
set in a host thread; the simulator's emulated drives (the firmware core) and pybullet
physics in lockstep.  The rig's scripted operator pushes the master's tip with 1 N
(0.16 N.m); a post stops the slave near 0.28 rad.  Host rates 1 kHz (the rig's) and 2 kHz
(rig and robot description re-timed here).
"""

import dataclasses
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pybullet")
LIB = Path(__file__).resolve().parents[2] / "build" / "libacceldrive_host.so"
if not LIB.exists():
    pytest.skip("simulator drive library not built (make: BUILD_ALL)", allow_module_level=True)

from acceldrive.drive import load_robot  # noqa: E402
from acceldrive.experiments.bilateral import TABLE_3_2, BilateralController  # noqa: E402
from acceldrive.experiments.runner import FunctionSetController  # noqa: E402
from acceldrive.experiments.simrun import run_on_sim  # noqa: E402
from acceldrive.sim.rig import load_rig  # noqa: E402

ROBOT = Path(__file__).resolve().parents[2] / "host" / "acceldrive" / "experiments" / "robots" / "bilateral.toml"


def _run(stage, tmp_path, period_s=1e-3):
    rig = dataclasses.replace(load_rig("bilateral"), host_period_s=period_s)
    robot = dataclasses.replace(load_robot(ROBOT), rate_hz=1.0 / period_s)
    ctrl = FunctionSetController(BilateralController(stage).fs)
    res = run_on_sim(rig, ctrl, robot, int(round(2.0 / period_s)), report=tmp_path / f"stage{stage}")
    h = res.host_trace  # cycle, t, q_m, q_s, v_m, v_s, f_m, f_s, a_m, a_s
    return res, h


@pytest.mark.parametrize("period_s", [1e-3, 5e-4], ids=["1kHz", "2kHz"])
def test_sim_stage2_rigid_coupling_touching(tmp_path, period_s):
    res, h = _run(2, tmp_path, period_s)
    rep = res.drive_interface.stats.report()
    assert rep["missing"] == 0 and rep["late"] == 0 and rep["malformed"] == {}
    t = h[:, 0] * period_s  # host time from the first cycle (the operator pushes 1 N from about 0.5 s to 2.0 s)
    static = h[(t > 1.5) & (t < 1.8)]
    moving = h[np.abs(h[:, 4]) > 0.05]
    dx_static = np.abs(static[:, 2] - static[:, 3])
    fsum = np.abs(static[:, 6] + static[:, 7])
    print(f"sim stage 2 at {1 / period_s:.0f} Hz: slave stopped at {static[-1, 3]:.4f} rad, |x_m-x_s| static max {dx_static.max()*1e3:.2f} mrad,"
          f" while moving max {np.abs(moving[:, 2] - moving[:, 3]).max()*1e3:.2f} mrad; |f_m+f_s| static mean"
          f" {fsum.mean()*1e3:.1f} mN.m at master force {static[:, 6].mean():.3f} N.m")
    assert 0.25 < static[-1, 3] < 0.33  # the slave reached the post
    assert len(moving) > 100  # the operator did move the pair
    assert dx_static.max() < 2e-3  # positions agree within 2 mrad in contact
    assert np.abs(moving[:, 2] - moving[:, 3]).max() < 10e-3  # and within 10 mrad while moving
    assert static[:, 6].mean() > 0.05  # the operator pushes (less the gear's Coulomb friction)
    assert fsum.mean() < 0.2 * static[:, 6].mean()  # forces agree: the slave feels the operator's push


def test_sim_stage1_spring_coupling(tmp_path):
    res, h = _run(1, tmp_path)
    t = h[:, 0] * 1e-3
    static = h[(t > 1.5) & (t < 1.8)]
    x_minus = (static[:, 2] - static[:, 3]) / 2
    f_minus = static[:, 6] - static[:, 7]
    k = float(np.mean(f_minus) / np.mean(x_minus))
    print(f"sim stage 1: x_m - x_s = {2 * x_minus.mean() * 1e3:.2f} mrad, f_-/x_- = {k:.2f} N.m/rad (K_- = {TABLE_3_2.k_minus})")
    assert 2 * x_minus.mean() > 5e-3  # a spring: the master goes further than the slave
    assert k == pytest.approx(TABLE_3_2.k_minus, rel=0.15)
