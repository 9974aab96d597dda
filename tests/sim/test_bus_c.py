"""The C bus (plant.CBus, hil_sim/csrc/sim_bus.c) gives the frames, times and runs of bus.py's model."""

from __future__ import annotations

import can
import numpy as np
import pytest

from acceldrive.sim import plant
from acceldrive.sim.harness import run_rig
from acceldrive.sim.rig import RIGS_DIR, load_rig
from acceldrive.sim.sim import CycleOrder, SimOptions

pytestmark = pytest.mark.skipif(not plant.available(), reason="build/libacceldrive_sim.so not built (make)")


def stand_law(rig):
    targets = [j.initial_pos_rad for j in rig.joints]
    return lambda t, fb: [900.0 * (q - f.pos_rad) - 60.0 * f.vel_rad_s for q, f in zip(targets, fb)]


def _frames(path):
    return [(m.timestamp, m.arbitration_id, bytes(m.data), m.is_fd, m.bitrate_switch) for m in can.LogReader(str(path))]


@pytest.mark.parametrize("order", [CycleOrder.FEEDBACK, CycleOrder.BATCH])
def test_c_bus_equals_python_bus_on_the_loaded_biped(tmp_path, order):
    rig = load_rig("biped3d")  # 10 drives, FD, ~80 % bus load: queueing, arbitration, late feedback
    out = {}
    for bus_c in (False, True):
        log = tmp_path / f"{bus_c}.blf"
        res = run_rig(rig, stand_law(rig), 0.15, record_path=log,
                      options=SimOptions(bus_c=bus_c, cycle_order=order, progress=False))
        assert res.summary["bus_model"] == ("c" if bus_c else "python")
        out[bus_c] = (res, _frames(log))
    (a, fa), (b, fb) = out[False], out[True]
    assert len(fa) > 1500 and fa == fb
    for key in ("pos_rad", "cur_A", "drive_tau_dis_Nm"):
        assert np.array_equal(a.trace[key], b.trace[key]), key
    for key in ("latency", "meas_to_act_us", "drive_frame_rejects", "frames_to_host", "host_timeouts"):
        assert a.summary[key] == b.summary[key], key
    sa, sb = a.summary["bus"], b.summary["bus"]
    for key in ("frames", "load", "dropped_tx_queue_full", "max_queue_frames"):
        assert sa[key] == sb[key], key
    assert a.sim.tick_latency_ns == b.sim.tick_latency_ns


def _compare(rig, tmp_path, duration_s, **opt):
    out = {}
    for bus_c in (False, True):
        log = tmp_path / f"{rig.name}-{bus_c}.log"
        res = run_rig(rig, stand_law(rig), duration_s, record_path=log,
                      options=SimOptions(bus_c=bus_c, progress=False, **opt))
        assert res.summary["bus_model"] == ("c" if bus_c else "python")
        out[bus_c] = (res, _frames(log))
    return out[False], out[True]


def test_c_bus_classic_overload_drops_like_the_python_bus(tmp_path):
    # classic 1 Mbit/s cannot carry 10 joints at 1 kHz: full tx queues, dropped frames, CRC-15 stuffing
    src = (RIGS_DIR / "biped3d.toml").read_text().replace('[bus]\nmode = "fd"', '[bus]\nmode = "classic"')
    src = src.replace('urdf = "biped3d.urdf"', f'urdf = "{RIGS_DIR / "biped3d.urdf"}"')
    toml = tmp_path / "biped3d_classic.toml"
    toml.write_text(src)
    rig = load_rig(toml)
    (a, fa), (b, fb) = _compare(rig, tmp_path, 0.1)
    assert a.summary["bus"]["dropped_tx_queue_full"] > 100
    assert fa == fb
    for key in ("frames", "load", "dropped_tx_queue_full", "max_queue_frames"):
        assert a.summary["bus"][key] == b.summary["bus"][key], key
    assert np.array_equal(a.trace["cur_A"], b.trace["cur_A"])


def test_frame_faults_use_the_python_bus():
    from acceldrive.sim.faults import Fault, FaultSchedule
    res = run_rig(load_rig("flywheel"), lambda t, fb: [1.0], 0.05,
                  faults=FaultSchedule([Fault("frame_loss", 0.01, 0.01)]), options=SimOptions(progress=False))
    assert res.summary["bus_model"] == "python" and res.summary["bus"]["lost"] > 0
