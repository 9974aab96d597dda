"""Coordinate layers between real motors and function coordinates (thesis 4.6.1, Fig. 4-20).

    x_v = vT_r x_r                     (twin drive: sum / difference virtual motors, 4.47-4.50)
    x_a = fk(x_v)                      (direct kinematics; aT_v = d fk / d x_v, a Jacobian)
    x_a' = aT_v x_v',  x_v' = vT_r x_r'  (4.28 chain)
    fT_r = fT_a aT_v vT_r              (4.30; fT_a is made of the functions' workspace rows)

Forces go the other way by virtual work (power f_a . x_a' = f_r . x_r'):

    f_v = vT_r^-T f_r,   f_a = aT_v^-T f_v

so a joint's reaction-torque estimate becomes an arm-tip force as the seed's RFOB-based
arm-tip force of 4.6.1 (4.27).  In the one-dimensional systems (4.2-4.5) and the
bilateral system (ch. 3) both layers are the identity and f_a = f_r.

vT_r is a constant matrix; aT_v is either a constant matrix or a callable returning the
Jacobian at x_v (then ``forward`` gives x_a).  Both must be square M x M (4.6.1).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

__all__ = ["Layers", "LayerState"]


@dataclass
class LayerState:
    x_r: np.ndarray
    x_v: np.ndarray
    x_a: np.ndarray
    f_r: np.ndarray
    f_v: np.ndarray
    f_a: np.ndarray
    vT_r: np.ndarray
    aT_r: np.ndarray  # aT_v vT_r


class Layers:
    """vT_r and aT_v of one robot system with M real motors."""

    def __init__(
        self,
        n_real: int,
        vT_r: np.ndarray | None = None,
        aT_v: np.ndarray | Callable[[np.ndarray], np.ndarray] | None = None,
        forward: Callable[[np.ndarray], np.ndarray] | None = None,
    ) -> None:
        self.n = int(n_real)
        self.vT_r = np.eye(self.n) if vT_r is None else np.asarray(vT_r, dtype=float)
        if self.vT_r.shape != (self.n, self.n):
            raise ValueError(f"Layers: vT_r must be {self.n}x{self.n}, got {self.vT_r.shape}")
        if np.linalg.matrix_rank(self.vT_r) < self.n:
            raise ValueError("Layers: vT_r is singular; real motors cannot be recovered from virtual motors")
        self._vT_r_inv_T = np.linalg.inv(self.vT_r).T
        self.dynamic = callable(aT_v)
        if self.dynamic:
            if forward is None:
                raise ValueError("Layers: a pose-dependent aT_v (Jacobian) needs `forward` (direct kinematics)")
            self._jac = aT_v
            self._forward = forward
        else:
            self._aT_v = np.eye(self.n) if aT_v is None else np.asarray(aT_v, dtype=float)
            if self._aT_v.shape != (self.n, self.n):
                raise ValueError(f"Layers: aT_v must be {self.n}x{self.n}, got {self._aT_v.shape}")
            self._aT_r = self._aT_v @ self.vT_r
            self._aT_v_inv_T = np.linalg.inv(self._aT_v).T
            self._forward = forward
        self._identity = (not self.dynamic) and np.array_equal(self.vT_r, np.eye(self.n)) and np.array_equal(self._aT_v, np.eye(self.n)) and forward is None

    def update(self, x_r: np.ndarray, f_r: np.ndarray) -> LayerState:
        if self._identity:
            return LayerState(x_r, x_r, x_r, f_r, f_r, f_r, self.vT_r, self.vT_r)
        x_v = self.vT_r @ x_r
        f_v = self._vT_r_inv_T @ f_r
        if self.dynamic:
            aT_v = np.asarray(self._jac(x_v), dtype=float)
            x_a = np.asarray(self._forward(x_v), dtype=float)
            f_a = np.linalg.solve(aT_v.T, f_v)
            aT_r = aT_v @ self.vT_r
        else:
            x_a = self._aT_v @ x_v if self._forward is None else np.asarray(self._forward(x_v), dtype=float)
            f_a = self._aT_v_inv_T @ f_v
            aT_r = self._aT_r
        return LayerState(x_r, x_v, x_a, f_r, f_v, f_a, self.vT_r, aT_r)
