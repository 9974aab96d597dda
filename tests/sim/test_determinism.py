"""Lockstep runs repeat bit for bit: frames, their bus times and every traced signal."""

from __future__ import annotations

import can
import numpy as np

from acceldrive.sim.experiments import FlywheelSpec, run_flywheel
from acceldrive.sim.sim import SimOptions, TimeMode
from acceldrive.sim.harness import run_rig
from acceldrive.sim.rig import load_rig

SPEC = FlywheelSpec(ramp_s=0.2, disturbance_start_s=0.25, disturbance_duration_s=0.05, duration_s=0.4)


def _frames(path):
    return [(m.timestamp, m.arbitration_id, bytes(m.data), m.is_fd) for m in can.LogReader(str(path))]


def test_two_lockstep_runs_are_bit_identical(tmp_path):
    runs = []
    for i in range(2):
        log = tmp_path / f"run{i}.blf"
        _, res = run_flywheel("S", 50.0, SPEC, record_path=log, progress=False)
        runs.append((res, _frames(log)))
    (a, fa), (b, fb) = runs
    assert len(fa) > 1000
    assert fa == fb
    for key in ("pos_rad", "vel_rad_s", "cur_A", "drive_vel_rad_s", "drive_tau_dis_Nm", "fast_cur_A"):
        assert np.array_equal(a.trace[key], b.trace[key]), key
    # and a different run is not: M method instead of S
    _, c = run_flywheel("M", 50.0, SPEC, progress=False)
    assert not np.array_equal(a.trace["cur_A"], c.trace["cur_A"])


def test_realtime_pacing_runs_the_same_loop():
    rig = load_rig("flywheel")
    res = run_rig(rig, lambda t, fb: [5.0], 0.2, options=SimOptions(time_mode=TimeMode.REALTIME, trace=True))
    # paced runs take what the host sent by each cycle; the loop still closes over the bus
    assert res.summary["time_mode"] == "realtime"
    assert res.summary["frames_to_host"] > 60  # of 200 cycles: the host answers whenever its feedback came
    assert res.summary["host_timeouts"] == 0  # nothing waits in real-time mode
    assert res.summary["drives"][0]["cnt_ref_ok"] > 30  # references reached the drive over the bus
