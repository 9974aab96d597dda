"""The firmware estimators (through the host library) against independent numpy
models on random trajectories (hypothesis)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from acceldrive.drivecore import VelEstimator, vel_replay

P, TS = 2000, 100e-6
WU = 2 * np.pi / (P * TS)


def trajectory(seed: int, n: int, v_max: float) -> np.ndarray:
    """Smooth random position in counts (speed within +-v_max counts/sample)."""
    rng = np.random.default_rng(seed)
    knots = rng.uniform(-v_max, v_max, n // 500 + 2)
    v = np.interp(np.arange(n), np.linspace(0, n, len(knots)), knots)
    return np.floor(np.cumsum(v) + rng.uniform(0, 1)).astype(np.int64)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31), n=st.integers(1, 300), v_max=st.floats(0.01, 6.0))
def test_m_method_is_the_moving_average(seed: int, n: int, v_max: float) -> None:
    counts = trajectory(seed, 4000, v_max)
    vel, delay, _ = vel_replay(VelEstimator("m", P, TS, n, 100.0), counts)
    ref = (counts[n:] - counts[:-n]) * WU / n
    assert np.max(np.abs(vel[n:] - ref)) <= 1e-5 * max(1.0, float(np.max(np.abs(ref))))
    assert np.allclose(delay[n:], n / 2 * TS, rtol=1e-6, atol=0)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31), v_max=st.floats(0.02, 0.9))
def test_t_method_is_counts_over_interval(seed: int, v_max: float) -> None:
    counts = trajectory(seed, 4000, v_max)
    # compulsory interval beyond any gap in these records: the pure T method
    vel, _, _ = vel_replay(VelEstimator("t", P, TS, 1, None, n_opt_samples=1024), counts)
    dc = np.diff(counts)
    idx = np.nonzero(dc)[0] + 1  # samples with a count
    if len(idx) < 2 or np.max(np.diff(idx)) >= 1024:
        return
    for a, b in zip(idx[:-1], idx[1:]):
        want = (counts[b] - counts[a]) * WU / (b - a)
        assert abs(float(vel[b]) - want) <= 1e-4 * max(1.0, abs(want))
        assert float(vel[b - 1]) == float(vel[a])  # held in between
