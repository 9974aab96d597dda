"""Lockstep cycle order: with CycleOrder.FEEDBACK the references computed from SYNC k's feedback reach the
drives in cycle k (as on a real bus where the host waits for feedback), with BATCH one host cycle later."""

from __future__ import annotations

import pytest

from acceldrive.sim.harness import run_rig
from acceldrive.sim.rig import load_rig
from acceldrive.sim.sim import CycleOrder, SimOptions


def _run(order: CycleOrder, host: str = "inline", **kw):
    law = lambda t, fb: [20.0 * (5.0 - fb[0].vel_rad_s)]  # noqa: E731
    return run_rig(load_rig("flywheel"), law, 0.2, host=host,
                   options=SimOptions(cycle_order=order, trace=True, progress=False, **kw))


def test_measurement_to_actuation_delay_drops_by_a_host_cycle():
    batch = _run(CycleOrder.BATCH).summary
    fb = _run(CycleOrder.FEEDBACK).summary
    for s in (batch, fb):
        assert s["host_timeouts"] == 0 and s["host"]["missing_feedback_cycles"] == 0
        assert s["meas_to_act_us"]["n"] >= 195
    # BATCH: Sync k's tick -> the reference sent with Sync k+1 (1 ms later) taken one tick after its frame ends
    assert batch["meas_to_act_us"]["p50"] == pytest.approx(1100.0, abs=1.0)
    # FEEDBACK: Sync (49 us) + FbFd (67 us) end in the 2nd step, reference (~50 us) taken at the 3rd tick
    assert fb["meas_to_act_us"]["p50"] == pytest.approx(200.0, abs=1.0)
    assert batch["meas_to_act_us"]["p50"] - fb["meas_to_act_us"]["p50"] >= 900.0  # about one host cycle
    assert fb["cycle_order"] == "feedback" and fb["refs_phases"] == 200 and fb["refs_phases_at_deadline"] == 0


def test_feedback_order_with_a_thread_host_gives_the_inline_frames():
    a = _run(CycleOrder.FEEDBACK)
    b = _run(CycleOrder.FEEDBACK, host="thread")
    assert b.summary["host_timeouts"] == 0
    assert (a.trace["vel_rad_s"] == b.trace["vel_rad_s"]).all()  # same frames, same times: same run
    assert a.summary["meas_to_act_us"] == b.summary["meas_to_act_us"]


def test_feedback_deadline_starts_the_references_phase_without_all_feedback():
    # a 0.1 ms deadline: the FbFd (ends ~116 us after t_k) is never there in time; the host gets it next cycle
    s = _run(CycleOrder.FEEDBACK, feedback_deadline_s=1e-4).summary
    assert s["refs_phases"] == 200 and s["refs_phases_at_deadline"] == 200
    assert s["host_timeouts"] == 0
    assert s["meas_to_act_us"]["p50"] == pytest.approx(1100.0, abs=101.0)  # back to about a cycle's delay
