"""The 18-joint parallel-link set of 4.7 on an ideal acceleration-controlled plant (x_r'' = a_ref).

With a disturbance observer in every drive the joints follow a_ref exactly (4.6.2); the
external force reaches the controller only through the reaction-force estimate f_r =
aT_r^T f_a.  A force on arm A's tip along d must then move the three arms in the grasping
mode only (Step 1: spring coupling there, rigid couplings elsewhere), by f / K_p.
"""

import numpy as np
import pytest

from acceldrive.experiments.parallel_link import DEFAULT_POSE, K_P, _forward, parallel_link_layers, parallel_link_set
from acceldrive.functions import SingularConfigurationError

DT = 1e-3


def test_step1_force_moves_only_the_grasping_mode():
    fs = parallel_link_set(1)
    layers = parallel_link_layers()
    q = DEFAULT_POSE.copy()
    v = np.zeros(18)
    x_a0 = _forward(layers.vT_r @ q)
    f_a = np.zeros(18)
    f_a[0] = 1.0  # 1 N on arm A's tip along d (arm coordinates [d, theta, z, sums] x 3)
    for k in range(3000):
        ls = layers.update(q, np.zeros(18))
        f_r = ls.aT_r.T @ f_a  # what the drives' reaction-force observers report (virtual work)
        a = fs.step(q, v, f_r, k * DT, DT)
        v = v + a * DT
        q = q + v * DT
    dx = _forward(layers.vT_r @ q) - x_a0
    d = dx[[0, 6, 12]]
    others = np.delete(dx, [0, 6, 12])
    print("grasping mode: d_A, d_B, d_C moved (mm)", np.round(d * 1e3, 4), "largest other motion (um)", np.abs(others).max() * 1e6)
    assert d.sum() == pytest.approx(1.0 / K_P, rel=0.03)  # spring of the grasping mode: f / K_p = 1.67 mm
    assert np.allclose(d, d.sum() / 3, rtol=0.03)  # modes 2, 3 rigid: the three arms move together
    assert np.abs(others).max() < 2e-6  # theta, z and the sum motors stay (below 2 um / 2 urad)


def test_singular_pose_is_reported_not_inverted():
    fs = parallel_link_set(2)
    q = np.linalg.solve(parallel_link_layers().vT_r, np.tile([0.0, 0.3, 0.0, 0.0, 0.0, 0.0], 3))  # elbow straight: J singular
    with pytest.raises(SingularConfigurationError):
        fs.step(q, np.zeros(18), np.zeros(18), 0.0, DT)
