"""Thesis 5.9.2 on the simulator: with the shaft's micro-oscillation (5.7.1) the reaction-torque estimate
while pressing is quieter under the S method at 8100 pulses/rev than under the M method at 81000."""

import pytest

from acceldrive.sim.experiments import run_force_sensing


def test_s_method_at_8100_is_quieter_pressing_than_m_at_81000():
    s = run_force_sensing("S", 8100, duration_s=1.5)
    m = run_force_sensing("M", 81000, duration_s=1.5)
    # both press the post with the torque the compliance law applies (joint side, N m)
    for r in (s, m):
        assert r["reac_mean_pressing_Nm"] == pytest.approx(r["applied_pressing_Nm"], abs=0.01)
        assert 0.15 < r["reac_mean_pressing_Nm"] < 0.36  # the command still rises: J kp (q_ref - q)
    # 5.7.1: S cancels the alternate counts of the oscillating shaft; M sees them (measured 0.4 vs 2.3 mN m)
    assert s["reac_noise_pressing_Nm"] < 0.5 * m["reac_noise_pressing_Nm"]
    assert s["reac_noise_pressing_Nm"] < 1e-3
