"""TEST FIXTURE: a numpy plant of acceleration-controlled joints for the host control-law tests.

Not product code; the simulator (acceldrive.sim) replaces it for closed-loop experiments.

Each actuated body i (mass or inertia m_i) is driven by an ideal current loop and a drive
that runs, at the drive rate dt_drive (0.1 ms, the seed's sampling period):

    tau_i   = m_n,i a_ref,i + d_hat_i                       acceleration control with a DOB (5.3)
    d_hat_i = LPF_g(tau_i + g m_n,i v_i) - g m_n,i v_i      pseudo-derivative DOB, cutoff g
    f_hat_i = -(LPF_gr(tau_i + gr m_n,i v_i) - gr m_n,i v_i - mu_n,i v_i)   reaction force observer
    m_i x_i'' = tau_i + f_ext,i - mu_i v_i - c_i sign(v_i)  (semi-implicit Euler)

A broken actuator gives tau_i = 0.  Passive bodies (loads) have no drive.  The host
reference a_ref is held for a host period (zero-order hold) and applied ``delay_cycles``
host cycles after the state it was computed from was sampled (a SYNC-to-reference
latency).  Interaction forces (contacts, operator, environment) come from a callback
``forces(t, x, v) -> f`` over all bodies.
"""

from __future__ import annotations

import math
from collections import deque
from typing import Callable

import numpy as np


class Plant:
    def __init__(
        self,
        masses: list[float],
        actuated: list[bool],
        forces: Callable[[float, np.ndarray, np.ndarray], np.ndarray],
        *,
        friction: list[float] | None = None,
        coulomb: list[float] | None = None,
        g_dob_rad_s: float = 1000.0,
        g_rfob_rad_s: float = 700.0,
        dt_drive_s: float = 1e-4,
        x0: list[float] | None = None,
        v0: list[float] | None = None,
    ) -> None:
        self.m = np.asarray(masses, dtype=float)
        self.n = self.m.size
        self.act = np.asarray(actuated, dtype=bool)
        self.forces = forces
        self.mu = np.zeros(self.n) if friction is None else np.asarray(friction, dtype=float)
        self.c = np.zeros(self.n) if coulomb is None else np.asarray(coulomb, dtype=float)
        self.dt = dt_drive_s
        self.x = np.zeros(self.n) if x0 is None else np.asarray(x0, dtype=float).copy()
        self.v = np.zeros(self.n) if v0 is None else np.asarray(v0, dtype=float).copy()
        self.t = 0.0
        self.g, self.gr = g_dob_rad_s, g_rfob_rad_s
        self.ag = 1.0 - math.exp(-g_dob_rad_s * dt_drive_s)
        self.ar = 1.0 - math.exp(-g_rfob_rad_s * dt_drive_s)
        self.z = self.g * self.m * self.v  # DOB filter states (steady at start)
        self.zr = self.gr * self.m * self.v
        self.tau = np.zeros(self.n)
        self.f_hat = np.zeros(self.n)
        self.d_hat = np.zeros(self.n)
        self.broken = np.zeros(self.n, dtype=bool)
        self.f_ext = np.zeros(self.n)

    def run(self, a_ref: np.ndarray, duration_s: float) -> None:
        """Apply joint acceleration references (actuated bodies, in order) for duration_s."""
        a = np.zeros(self.n)
        a[self.act] = a_ref
        steps = max(1, int(round(duration_s / self.dt)))
        for _ in range(steps):
            self.d_hat = self.z - self.g * self.m * self.v
            tau = np.where(self.act & ~self.broken, self.m * a + self.d_hat, 0.0)
            f = self.forces(self.t, self.x, self.v)
            self.f_ext = f
            acc = (tau + f - self.mu * self.v - self.c * np.sign(self.v)) / self.m
            self.v = self.v + acc * self.dt
            self.x = self.x + self.v * self.dt
            self.t += self.dt
            # observers see the torque they applied and the new velocity
            self.z += self.ag * (tau + self.g * self.m * self.v - self.z)
            self.zr += self.ar * (tau + self.gr * self.m * self.v - self.zr)
            self.f_hat = -(self.zr - self.gr * self.m * self.v - self.mu * self.v)
            self.tau = tau


class HostLoop:
    """Runs a controller ``ctrl(t, x, v, f_hat) -> a_ref`` at the host period against a Plant."""

    def __init__(self, plant: Plant, ctrl: Callable, host_dt_s: float, delay_cycles: int = 1) -> None:
        self.plant = plant
        self.ctrl = ctrl
        self.dt = host_dt_s
        self.queue: deque[np.ndarray] = deque([np.zeros(int(plant.act.sum()))] * delay_cycles)
        self.t = 0.0

    def run(self, duration_s: float, log: Callable | None = None) -> None:
        n = int(round(duration_s / self.dt))
        act = self.plant.act
        for _ in range(n):
            p = self.plant
            a = self.ctrl(self.t, p.x[act].copy(), p.v[act].copy(), p.f_hat[act].copy())
            self.queue.append(np.asarray(a, dtype=float))
            p.run(self.queue.popleft(), self.dt)
            self.t += self.dt
            if log is not None:
                log(self.t, p, a)
