"""Transformation matrices against the seed's equations (3.1-3.9, 4.18-4.20, 4.38-4.50)."""

import numpy as np
import pytest

from acceldrive.functions.matrices import (
    H2, SEED_T_4_18, SEED_T_4_19, SEED_T_4_20, T_DZ, bilateral_matrices, block_diag, cooperative_jacobian,
    hadamard, is_permutation, parallel_link_fS_a, parallel_link_fT_a, parallel_link_vT_r, scaling_matrix,
    virtual_mass_bilateral,
)


def test_hadamard_orders():
    assert np.array_equal(hadamard(2), H2)
    for n in (1, 2, 4, 8, 16):
        h = hadamard(n)
        assert np.array_equal(h @ h.T, n * np.eye(n))
    with pytest.raises(ValueError, match="power of two"):
        hadamard(6)


def test_equal_ratio_is_3_1():
    tx, tf = bilateral_matrices(1.0, 1.0)
    assert np.allclose(tx, 0.5 * H2)  # (3.1), (3.2)
    assert np.allclose(tf, H2)  # (3.3), (3.4)
    assert virtual_mass_bilateral(0.00535) == pytest.approx(0.0107)


@pytest.mark.parametrize("alpha,beta", [(1.0, 1.0), (2.0, 3.0), (0.5, 4.0)])
def test_scaling_matrix_inverse_3_6(alpha, beta):
    hs = scaling_matrix(alpha, beta)
    assert np.allclose(hs, [[1, beta], [1 / alpha, -1]])
    tx, tf = bilateral_matrices(alpha, beta)
    assert np.allclose(np.linalg.inv(tx), hs)  # (3.6): x_r = H_s x_f
    assert np.allclose(hs @ hs, (alpha + beta) / alpha * np.eye(2))
    # x_- = 0 <=> x_s = x_m / alpha ; f_+ = 0 <=> f_m = -beta f_s
    xm = 0.2
    assert (tx @ [xm, xm / alpha])[1] == pytest.approx(0.0)
    assert (tf @ [-beta * 0.7, 0.7])[0] == pytest.approx(0.0)
    with pytest.raises(ValueError, match="alpha"):
        scaling_matrix(0.0, 1.0)


def test_seed_1d_matrices_full_rank():
    for t in (SEED_T_4_18, SEED_T_4_19, SEED_T_4_20):
        assert np.linalg.matrix_rank(t) == 4  # (4.16) and (4.17) with N = M = 4


def test_parallel_link_matrices():
    s = parallel_link_fS_a()
    assert is_permutation(s)  # with the correction of row 16 (see matrices.py)
    fta = parallel_link_fT_a()
    assert fta.shape == (18, 18)
    assert np.array_equal(fta[:3, [0, 6, 12]], T_DZ)  # (4.39) on d_A, d_B, d_C
    assert np.array_equal(fta[3:6, [1, 7, 13]], T_DZ)  # (4.40) on theta
    assert np.array_equal(fta[6:9, [2, 8, 14]], T_DZ)  # (4.41) on z
    assert np.array_equal(fta[9:, [3, 4, 5, 9, 10, 11, 15, 16, 17]], np.eye(9))  # I_9, sum motors
    vtr = parallel_link_vT_r()
    one = vtr[:6, :6]
    assert np.array_equal(np.abs(one), np.abs(block_diag(H2, H2, H2))[[1, 3, 5, 0, 2, 4]])
    assert np.array_equal(one[:3] , [[1, -1, 0, 0, 0, 0], [0, 0, 1, -1, 0, 0], [0, 0, 0, 0, 1, -1]])
    jac = block_diag(*([block_diag(np.array([[1.0, 0.2, 0], [0, 1.0, 0.1], [0.3, 0, 1.0]]), np.eye(3))] * 3))
    ftr = cooperative_jacobian(fta, jac, vtr)  # (4.30)
    assert np.linalg.matrix_rank(ftr) == 18
    with pytest.raises(ValueError, match="do not chain"):
        cooperative_jacobian(fta, np.eye(17), vtr)
