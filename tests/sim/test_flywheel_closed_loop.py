"""Closed loop over the emulated bus: flywheel of Table 5.1 under the 5.9.1 law, with the real drive core."""

from __future__ import annotations

import can
import numpy as np
import pytest

from acceldrive.protocol import PROTOCOL
from acceldrive.sim.experiments import FlywheelSpec, run_flywheel

# A shortened 5.9.1: ramp 0 -> 40 rad/s in 1 s, hold, 0.2 N m for 0.3 s at 1.5 s, end at 2.5 s.
SPEC = FlywheelSpec(ramp_s=1.0, disturbance_start_s=1.5, disturbance_duration_s=0.3, duration_s=2.5)


@pytest.fixture(scope="module")
def s_run(tmp_path_factory):
    log = tmp_path_factory.mktemp("fly") / "run.blf"
    metrics, res = run_flywheel("S", 50.0, SPEC, record_path=log, progress=False)
    return metrics, res, log


def test_tracks_the_ramp_and_rejects_the_disturbance(s_run):
    metrics, res, _ = s_run
    tr = res.trace
    t = tr["t_s"]
    _, omega_cmd, _ = SPEC.command(t)
    err = tr["vel_rad_s"][:, 0] - omega_cmd
    hold = (t > 1.2) & (t < 1.5)
    assert np.max(np.abs(err[hold])) < 2.0  # rad/s, during the hold at 40 rad/s
    assert abs(tr["vel_rad_s"][-1, 0] - 40.0) < 1.0  # back at 40 rad/s within 1 rad/s after the disturbance
    dist = (t > 1.5) & (t < 2.0)
    assert 0.2 < np.max(np.abs(err[dist])) < 5.0  # the 0.2 N m step is felt, and recovered from
    # the drive's disturbance observer sees the 0.2 N m (motor side), within 25 %; the injected current
    # drives the wheel forward, and the observer counts disturbances as load torque (J dw/dt = Kt i - tau_dis)
    late = (t > 1.7) & (t < 1.8)
    assert np.mean(tr["drive_tau_dis_Nm"][late, 0]) == pytest.approx(-0.2, rel=0.25)
    assert res.summary["host_timeouts"] == 0
    assert res.summary["host"]["param_failures"] == []


def test_host_set_the_parameters_over_the_bus(s_run):
    _, res, log = s_run
    names = [PROTOCOL.split_id(m.arbitration_id)[0] for m in can.LogReader(str(log))]
    assert names.count("ParamReq") == 3 and names.count("ParamResp") == 3
    assert names.count("Command") == 1 and names.count("CommandAck") == 1
    assert res.summary["drives"][0]["state"] == 2  # Enabled


def test_log_holds_every_frame_with_bus_timestamps(s_run):
    _, res, log = s_run
    frames = list(can.LogReader(str(log)))
    assert len(frames) == res.summary["bus"]["frames"]
    ts = np.array([m.timestamp for m in frames])
    assert np.all(np.diff(ts) > 0)  # one bus, frames end one after another
    syncs = [m for m in frames if m.arbitration_id == 0]
    assert len(syncs) == res.summary["host_cycles"]
    # Sync k is submitted at k ms and is the first frame of its cycle: it ends one Sync frame time later
    d = res.sim.bus.duration_ns(syncs[5]) * 1e-9
    assert syncs[5].timestamp == pytest.approx(0.005 + d, abs=1e-9)
