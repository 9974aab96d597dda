"""Environmental modes (thesis 2.66-2.75, Tables 2.4-2.7) on the 2-D biped's foot."""

import math

import numpy as np
import pytest

from acceldrive.gait import InvalidParameter
from acceldrive.gait.envmode import (HADAMARD_2, HADAMARD_4, EventPhaseMachine, Phase, PitchCompliance,
                                     contacts_from_modes_4, hip_endpoint_m, hip_trajectory, modes_2, modes_4,
                                     pitch_angle_rad, simulate_landing)
from acceldrive.gait.params import Biped2DParams, Table27

P2 = Biped2DParams()


def test_hadamard_identities_2_66_to_2_70():
    assert np.array_equal(HADAMARD_4 @ HADAMARD_4.T, 4 * np.eye(4))  # (2.68), n = 4
    assert np.allclose(np.linalg.inv(HADAMARD_4), HADAMARD_4 / 4)  # (2.69)
    assert np.array_equal(HADAMARD_2 @ HADAMARD_2.T, 2 * np.eye(2))
    rng = np.random.default_rng(0)
    e = rng.normal(size=4)
    assert np.allclose(contacts_from_modes_4(modes_4(e)), e)  # (2.66) then (2.69)
    # pure modes give the contact patterns of Fig. 2-27
    assert np.array_equal(contacts_from_modes_4([1, 0, 0, 0]), [1, 1, 1, 1])  # heaving
    assert np.array_equal(contacts_from_modes_4([0, 0, 1, 0]), [1, 1, -1, -1])  # pitching
    assert np.array_equal(contacts_from_modes_4([0, 0, 0, 1]), [1, -1, -1, 1])  # twisting
    h, p = modes_2(50.0, 10.0)  # (2.70): toe 50 N, heel 10 N
    assert (h, p) == (30.0, 20.0)


def test_pitch_angle_from_position_mode():
    L = P2.foot_length_m
    slope = math.radians(10)
    z_toe, z_heel = L * math.sin(slope), 0.0
    _, pp = modes_2(z_toe, z_heel)
    assert pitch_angle_rad(pp) == pytest.approx(slope, abs=1e-12)
    with pytest.raises(InvalidParameter, match="half the foot length"):
        pitch_angle_rad(0.2)


def test_compliance_2_74_steady_state():
    c = PitchCompliance(m_c=1.0, d_c=80.0, k_c=100.0, k_f=1.0)
    for _ in range(20000):
        c.step(5.0)
    assert c.q_rad == pytest.approx(1.0 * 5.0 / 100.0, rel=1e-6)  # K_f F_p / K_c


def test_landing_on_the_unknown_10_degree_slope():
    slope = math.radians(10.0)
    stiff = simulate_landing(slope, None)
    soft = simulate_landing(slope, PitchCompliance())
    # position control drives the toe into the slope; compliance on the pitching mode yields
    assert stiff.peak_toe_force_N > 800.0
    assert soft.peak_toe_force_N < 0.3 * stiff.peak_toe_force_N
    # event-driven phases: contact -> double support when F_p has returned to zero (toe landed)
    assert [e.phase for e in soft.events] == [Phase.CONTACT, Phase.DOUBLE]
    assert [e.phase for e in stiff.events] == [Phase.CONTACT]  # never settles: F_p stays large
    # pitching estimate approaches the slope (Table 2.7: 0.158 .. 0.197 rad over steps 5-7)
    assert soft.pitch_estimate_rad == pytest.approx(slope, abs=0.01)
    t27 = Table27().pitching_rad
    assert min(t27[4:]) - 0.01 < soft.pitch_estimate_rad < max(t27[4:])
    flat = simulate_landing(0.0, PitchCompliance())
    assert abs(flat.pitch_estimate_rad) < 0.01


def test_hip_endpoint_from_the_heaving_mode_and_phase_return():
    soft = simulate_landing(math.radians(10.0), PitchCompliance())
    x_end, z_end = hip_endpoint_m(0.30, soft.heave_estimate_m)
    assert z_end == pytest.approx(P2.waist_height_m + soft.heave_estimate_m)
    p0, v0, _ = hip_trajectory(0.0, (0.1, 0.5), (x_end, z_end))
    p1, v1, _ = hip_trajectory(P2.t_double_s, (0.1, 0.5), (x_end, z_end))
    assert np.allclose(p1, (x_end, z_end)) and np.allclose(v0, 0) and np.allclose(v1, 0, atol=1e-12)
    m = EventPhaseMachine(phase=Phase.DOUBLE)
    assert m.update(1.0, 30.0, 30.0, 0.0, 0.0, hip_at_endpoint=True) is Phase.SINGLE
    assert m.update(1.1, 5.0, 0.0, 0.0, 0.0, hip_at_endpoint=False) is Phase.SINGLE  # below thresholds
    assert m.update(1.2, 0.0, 40.0, 0.0, 0.0, hip_at_endpoint=False) is Phase.CONTACT  # heel strike


def test_contact_timeout_goes_on_to_double_support_with_the_modes():
    """Plain position control keeps the toe pressed (F_p never back to zero): the documented timeout."""
    m = EventPhaseMachine(contact_timeout_s=0.5)
    assert m.update(0.0, 0.0, 40.0, 0.0, 0.0, hip_at_endpoint=False) is Phase.CONTACT  # heel strike
    assert m.update(0.4, 200.0, 40.0, 0.05, 0.0, hip_at_endpoint=False) is Phase.CONTACT  # F_p = 80 N
    assert m.update(0.5, 200.0, 40.0, 0.05, 0.0, hip_at_endpoint=False) is Phase.DOUBLE
    assert m.events[-1].reason.startswith("timeout 0.50 s with F_p=80.0 N")
    assert m.position_modes == pytest.approx((0.025, 0.025))
    assert EventPhaseMachine().contact_timeout_s is None  # by default only F_p back to zero ends CONTACT
