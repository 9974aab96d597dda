"""Shared helpers for the gait tests (imported by name; pytest puts this folder on sys.path)."""

import numpy as np


def rk4(f, x0, t_end, dt):
    """Fixed-step RK4 of x' = f(t, x) from 0 to t_end; returns the final state."""
    x = np.array(x0, dtype=float)
    n = int(round(t_end / dt))
    t = 0.0
    for _ in range(n):
        k1 = f(t, x)
        k2 = f(t + dt / 2, x + dt / 2 * k1)
        k3 = f(t + dt / 2, x + dt / 2 * k2)
        k4 = f(t + dt, x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        t += dt
    return x
