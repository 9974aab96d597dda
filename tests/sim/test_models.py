"""Encoder and amplifier/motor models, in their units."""

from __future__ import annotations

import math

import numpy as np

from acceldrive.sim.encoder import EncoderBank, EncoderParams
from acceldrive.sim.motor import MotorBank, MotorParams


def test_encoder_x4_quantisation_and_gear():
    enc = EncoderBank([EncoderParams(pulses_per_rev=500), EncoderParams(pulses_per_rev=500)], np.array([1.0, 100.0]))
    one_count_rad = 2 * math.pi / 2000
    c = enc.counts(np.array([2.5 * one_count_rad, 2.5 * one_count_rad / 100.0]), 0.0)
    assert c.tolist() == [2, 2]
    c = enc.counts(np.array([-0.5 * one_count_rad, 2 * math.pi]), 0.0)
    assert c.tolist() == [-1, 2000 * 100]  # floor below zero; one joint turn = gear x 2000 counts


def test_encoder_scale_error_is_periodic_and_bounded():
    amp = 3 * 2 * math.pi / 2000  # three counts
    enc = EncoderBank([EncoderParams(pulses_per_rev=500, scale_error_rad=amp, scale_harmonic=1)], np.array([1.0]))
    theta = np.linspace(0, 2 * math.pi, 400, endpoint=False)
    err = [enc.counts(np.array([th]), 0.0)[0] - math.floor(th * 2000 / (2 * math.pi)) for th in theta]
    assert max(err) in (3, 4) and min(err) in (-3, -4)
    assert abs(np.mean(err)) < 0.6


def test_micro_oscillation_toggles_counts_at_standstill():
    amp = 1.5 * 2 * math.pi / 2000
    enc = EncoderBank([EncoderParams(pulses_per_rev=500, micro_amp_rad=amp, micro_freq_hz=50.0)], np.array([1.0]))
    counts = [enc.counts(np.array([0.0]), k * 1e-4)[0] for k in range(400)]
    assert set(counts) >= {-2, -1, 0, 1}


def test_missing_counts_and_injected_burst_and_stuck():
    enc = EncoderBank([EncoderParams(pulses_per_rev=500, miss_probability=0.2)], np.array([1.0]), seed=3)
    step = 2 * math.pi / 2000
    last = 0
    for k in range(1, 1001):
        last = enc.counts(np.array([k * step]), 0.0)[0]
    assert 700 < last < 900  # about 20 % of 1000 counts missed
    enc2 = EncoderBank([EncoderParams()], np.array([1.0]))
    enc2.inject_counts(0, -7)
    assert enc2.counts(np.array([0.0]), 0.0)[0] == -7
    enc2.stuck = np.array([True])  # faults are set as whole arrays (the simulator does)
    assert enc2.counts(np.array([1.0]), 0.0)[0] == -7


def test_motor_torque_gear_saturation_friction():
    m = MotorBank([MotorParams(kt_Nm_A=0.06, i_max_A=5.0, gear_ratio=10.0, coulomb_Nm=0.01, viscous_Nm_s_rad=0.001)])
    tau = m.torque(np.array([2.0]), np.array([0.0]), np.array([0.0]))
    assert math.isclose(tau[0], 10 * 0.06 * 2.0, rel_tol=1e-12)
    tau = m.torque(np.array([50.0]), np.array([0.0]), np.array([0.0]))
    assert math.isclose(tau[0], 10 * 0.06 * 5.0) and m.i_A[0] == 5.0  # saturated at 5 A
    tau = m.torque(np.array([0.0]), np.array([1.0]), np.array([0.0]))  # joint 1 rad/s = motor 10 rad/s
    assert math.isclose(tau[0], -10 * (0.01 * math.tanh(10 / 0.01) + 0.001 * 10), rel_tol=1e-9)


def test_torque_ripple_and_multirate_hold_and_breakdown():
    m = MotorBank([MotorParams(kt_Nm_A=0.1, ripple_frac=0.05, ripple_periods=4, cur_update_steps=3)])
    taus = [m.torque(np.array([float(k)]), np.array([0.0]), np.array([math.pi / 8]))[0] for k in range(6)]
    # held for three steps: references 0,1,2 -> 0; 3,4,5 -> 3; ripple at 4 periods/rev, theta = pi/8: sin = 1
    assert taus[:3] == [0.0, 0.0, 0.0]
    assert all(math.isclose(t, 0.1 * 1.05 * 3.0) for t in taus[3:])
    m.broken = np.array([True])
    assert m.torque(np.array([3.0]), np.array([0.0]), np.array([0.0]))[0] == 0.0  # no motor torque, no friction at rest


def test_reflected_inertia():
    assert math.isclose(MotorParams(rotor_inertia_kgm2=1.34e-5, gear_inertia_kgm2=0.079e-4,
                                    gear_ratio=100).reflected_inertia_kgm2, 0.213, rel_tol=1e-9)
