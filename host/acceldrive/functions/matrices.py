"""Transformation matrices of function-based control (thesis 3.3, 4.2.2, 4.4.4, 4.6.1, 4.7).

Equations implemented here (seed section and equation numbers):

* Hadamard matrix (3.1, 4.50): ``H_2 = [[1, 1], [1, -1]]``; ``hadamard(n)`` builds the
  Sylvester Hadamard matrix of order n = 2^k (``H_2n = [[H_n, H_n], [H_n, -H_n]]``),
  ``H_n @ H_n.T = n I``.
* Bilateral transformation in equal ratio (3.1-3.4): positions and velocities
  ``x_f = 1/2 H_2 x_r``, forces and torques ``f_f = H_2 f_r``.
* Scaling matrix (3.5-3.9): ``H_s = [[1, beta], [1/alpha, -1]]``,
  velocities ``x_f' = alpha/(alpha+beta) H_s x_r'`` (3.7), forces ``f_f = H_s f_r`` (3.8, 3.9),
  inverse ``x_r = H_s x_f`` (3.6), because ``H_s @ H_s = (alpha+beta)/alpha I``.
  Ambiguity: (3.5) prints the factor ``beta/(alpha+beta)`` for positions, which
  contradicts its own inverse (3.6) unless alpha = beta.  We use ``alpha/(alpha+beta)``
  for positions as for velocities (3.7) and accelerations (3.12), the only choice for
  which (3.6) holds and position is the integral of velocity.  At alpha = beta = 1 both
  readings give (3.1).  Meaning: x_- = 0 gives x_s = x_m / alpha (position scaling),
  f_+ = 0 gives f_m = -beta f_s (force scaling).
* Virtual mass of both bilateral coordinates (3.12-3.15): ``M_t = (alpha+beta)/alpha M``.
* Transformation matrices of the one-dimensional decentralized system (4.18-4.23).
* Cooperative Jacobian (4.30): ``fT_r = fT_a @ aT_v @ vT_r``.
* Parallel-link case (4.38-4.49): ``fT_a = blockdiag(T_d, T_theta, T_z, I_9) @ fS_a``,
  ``T_d = T_theta = T_z = [[1,1,1],[1,-1,0],[1,0,-1]]``, ``aT_v = blockdiag(aT_vA, aT_vB, aT_vC)``,
  ``vT_r = blockdiag(vS_r blockdiag(H_2,H_2,H_2)) x 3``.
  Ambiguities in the seed, and how we read them:
  - (4.42) prints row 16 of fS_a with its 1 in column 15 (a repeat of row 9), which
    makes fS_a singular; it is a permutation only with that 1 in column 16.  We use 16.
  - (4.44) writes ``aT_vA = blockdiag(I_3, J_A)`` (sum motors first) while fS_a's columns
    take d, theta, z as the first three entries of each arm.  We order each arm's
    coordinates as [d, theta, z, sum_1, sum_2, sum_3] and each arm's virtual motors as
    [diff_1, diff_2, diff_3, sum_1, sum_2, sum_3], so ``aT_vA = blockdiag(J_A, I_3)`` and
    ``vS_r`` picks the H_2 difference outputs first.  The structure (one Jacobian
    block and one identity block per arm) is the seed's; only the order differs.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "H2",
    "hadamard",
    "bilateral_matrices",
    "scaling_matrix",
    "virtual_mass_bilateral",
    "block_diag",
    "cooperative_jacobian",
    "is_permutation",
    "SEED_T_4_18",
    "SEED_T_4_19",
    "SEED_T_4_20",
    "SEED_T_4_21",
    "T_DZ",
    "parallel_link_fS_a",
    "parallel_link_fT_a",
    "parallel_link_vS_r",
    "parallel_link_vT_r",
]

H2 = np.array([[1.0, 1.0], [1.0, -1.0]])


def hadamard(n: int) -> np.ndarray:
    """Sylvester Hadamard matrix of order n (n a power of two); H @ H.T = n I."""
    if n < 1 or n & (n - 1):
        raise ValueError(f"hadamard: order {n} is not a power of two")
    h = np.ones((1, 1))
    while h.shape[0] < n:
        h = np.block([[h, h], [h, -h]])
    return h


def scaling_matrix(alpha: float, beta: float) -> np.ndarray:
    """H_s of (3.5): [[1, beta], [1/alpha, -1]]; alpha scales position, beta scales force."""
    if not (alpha > 0.0 and beta > 0.0):
        raise ValueError(f"scaling_matrix: alpha={alpha} and beta={beta} must both be > 0")
    return np.array([[1.0, beta], [1.0 / alpha, -1.0]])


def bilateral_matrices(alpha: float = 1.0, beta: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """(T_motion, T_force) for master/slave -> common/differential (3.1-3.9).

    T_motion = alpha/(alpha+beta) H_s applies to positions, velocities and accelerations;
    T_force = H_s applies to external forces and input torques.  Row 0 is the common
    coordinate (+), row 1 the differential coordinate (-).
    """
    hs = scaling_matrix(alpha, beta)
    return alpha / (alpha + beta) * hs, hs


def virtual_mass_bilateral(mass: float, alpha: float = 1.0, beta: float = 1.0) -> float:
    """M_t = (alpha+beta)/alpha M of (3.12, 3.13): the mass of either bilateral coordinate."""
    return (alpha + beta) / alpha * mass


def block_diag(*blocks: np.ndarray) -> np.ndarray:
    """Block-diagonal matrix of 2-D blocks (rectangular blocks allowed)."""
    rows = sum(b.shape[0] for b in blocks)
    cols = sum(b.shape[1] for b in blocks)
    out = np.zeros((rows, cols))
    r = c = 0
    for b in blocks:
        out[r : r + b.shape[0], c : c + b.shape[1]] = b
        r += b.shape[0]
        c += b.shape[1]
    return out


def cooperative_jacobian(fT_a: np.ndarray, aT_v: np.ndarray, vT_r: np.ndarray) -> np.ndarray:
    """fT_r = fT_a aT_v vT_r (4.30)."""
    if fT_a.shape[1] != aT_v.shape[0] or aT_v.shape[1] != vT_r.shape[0]:
        raise ValueError(
            f"cooperative_jacobian: shapes do not chain: fT_a {fT_a.shape}, aT_v {aT_v.shape}, vT_r {vT_r.shape}"
        )
    return fT_a @ aT_v @ vT_r


def is_permutation(p: np.ndarray) -> bool:
    """True when p is a square 0/1 matrix with exactly one 1 in every row and column."""
    if p.ndim != 2 or p.shape[0] != p.shape[1]:
        return False
    if not np.all((p == 0) | (p == 1)):
        return False
    return bool(np.all(p.sum(axis=0) == 1) and np.all(p.sum(axis=1) == 1))


# One-dimensional four-robot system, rows in priority order (4.18-4.20).
SEED_T_4_18 = np.array([[1, -1, 0, 0], [0, 0, 1, -1], [1, 1, -1, -1], [1, 1, 1, 1]], dtype=float)
SEED_T_4_19 = np.array([[1, 0, 0, 0], [1, -1, 0, 0], [0, 0, 1, -1], [1, 1, -1, -1]], dtype=float)
SEED_T_4_20 = np.array([[0, 0, 0, 1], [1, 0, 0, 0], [1, -1, 0, 0], [1, 1, -1, -1]], dtype=float)
# Two-arm grasp experiment (4.21-4.23): the same matrix in all three phases.
SEED_T_4_21 = np.array([[1, 1], [1, -1]], dtype=float)

# (4.39-4.41): sum mode, then differences of arm A with B and with C.
T_DZ = np.array([[1, 1, 1], [1, -1, 0], [1, 0, -1]], dtype=float)


def parallel_link_fS_a() -> np.ndarray:
    """fS_a of (4.42) with row 16's 1 in column 16 (see module docstring)."""
    cols = [1, 7, 13, 2, 8, 14, 3, 9, 15, 4, 5, 6, 10, 11, 12, 16, 17, 18]
    s = np.zeros((18, 18))
    for r, c in enumerate(cols):
        s[r, c - 1] = 1.0
    return s


def parallel_link_fT_a() -> np.ndarray:
    """fT_a = blockdiag(T_d, T_theta, T_z, I_9) fS_a (4.38)."""
    return block_diag(T_DZ, T_DZ, T_DZ, np.eye(9)) @ parallel_link_fS_a()


def parallel_link_vS_r() -> np.ndarray:
    """Per-arm reorder of blockdiag(H2,H2,H2) outputs [s1,d1,s2,d2,s3,d3] to [d1,d2,d3,s1,s2,s3] (cf. 4.49)."""
    order = [1, 3, 5, 0, 2, 4]
    s = np.zeros((6, 6))
    for r, c in enumerate(order):
        s[r, c] = 1.0
    return s


def parallel_link_vT_r() -> np.ndarray:
    """vT_r = blockdiag(vS_r blockdiag(H2,H2,H2)) for arms A, B, C (4.47, 4.48)."""
    one = parallel_link_vS_r() @ block_diag(H2, H2, H2)
    return block_diag(one, one, one)
