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


def s_method_model(counts: np.ndarray, s_min: int, n_c: int, cancel: bool = True,
                   alt_len: int = 64) -> tuple[np.ndarray, np.ndarray]:
    """Independent model of the S-method as vel.h reads the thesis (5.36, 5.7.1,
    5.8.3): base value, alterations, windows from the newest stored alteration at
    least s_min samples old (alt_len kept, the reset being the first), the undo
    of a disordered pair, the compulsory M measurement over n_c samples.
    Returns the estimate and its window after each sample."""
    n_s = len(counts)
    vel = np.zeros(n_s)
    win = np.zeros(n_s, dtype=np.int64)
    me_hist = np.zeros(n_s, dtype=np.int64)  # m_e per sample, cancelled pairs taken out
    events = [(0, 0)]  # (sample, counts since reset) of the stored alterations
    base = prev = cum = 0
    v = 0.0
    window = upd_at = last_sign = 0
    undo = None
    for n in range(1, n_s):
        me = int(counts[n] - counts[n - 1])
        me_hist[n] = me
        cum += me
        updated = False
        if me != base:
            if me == prev:
                base, last_sign, undo = me, 0, None
            else:
                sign = 1 if me > base else -1
                if cancel and undo is not None and last_sign != 0 and sign != last_sign:
                    v, window, upd_at, last_sign, undo_n, undo_dev = undo
                    updated = True
                    events.pop()
                    me_hist[n] -= me - base
                    me_hist[undo_n] -= undo_dev
                    undo = None
                else:
                    undo = (v, window, upd_at, last_sign, n, me - base)
                    last_sign = sign
                    old = [e for e in events if n - e[0] >= s_min]
                    start = old[-1] if old else events[0]
                    window = n - start[0]
                    v = WU * (cum - start[1]) / window
                    upd_at = n
                    updated = True
                    events.append((n, cum))
                    if len(events) > alt_len:
                        events.pop(0)
        prev = me
        if not updated and n - upd_at >= n_c:
            v = WU * float(np.sum(me_hist[max(1, n - n_c + 1):n + 1])) / n_c
            window, upd_at = n_c, n
        vel[n], win[n] = v, window
    return vel, win


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31), v_max=st.floats(0.01, 6.0), s_min=st.sampled_from([1, 2, 7, 32, 200]),
       jitter=st.sampled_from([0.0, 0.3, 0.7]))
def test_s_method_matches_the_model(seed: int, v_max: float, s_min: int, jitter: float) -> None:
    rng = np.random.default_rng(seed)
    n = 3000
    knots = rng.uniform(-v_max, v_max, n // 500 + 2)
    vel_cps = np.interp(np.arange(n), np.linspace(0, n, len(knots)), knots)
    # slow trajectory plus a sub-count shaft oscillation (exercises 5.7.1)
    x = np.cumsum(vel_cps) + rng.uniform(0, 1) + jitter * np.sin(2 * np.pi * 0.013 * np.arange(n))
    counts = np.floor(x).astype(np.int64)
    got, _, n_opt = vel_replay(VelEstimator("s", P, TS, 1, 100.0, s_min_window=s_min), counts)
    want, _ = s_method_model(counts, s_min, n_opt)
    err = np.abs(got.astype(np.float64) - want)
    assert np.max(err) <= 1e-5 * max(1.0, float(np.max(np.abs(want)))), int(np.argmax(err))
