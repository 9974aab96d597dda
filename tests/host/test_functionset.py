"""Function sets: selection, rank conditions, reconfiguration (4.6.5), TOML, against the seed's matrices."""

import numpy as np
import pytest

from acceldrive.experiments.decentralized import conveying_set
from acceldrive.functions import (
    FunctionSet, FunctionSetError, RigidCoupling, SpringCoupling, TorqueLimit, VelocityControl, load_function_set,
)
from acceldrive.functions.matrices import SEED_T_4_18, SEED_T_4_19, SEED_T_4_20

DT = 1e-3
Z4 = np.zeros(4)


def test_normal_set_is_4_18():
    fs = conveying_set()
    fs.step(Z4, Z4, Z4, 0.0, DT)
    assert fs.selected == ["grasp1", "grasp2", "RC", "IM"]
    assert np.array_equal(fs.T, SEED_T_4_18)
    assert fs.activity()["VL1"] == "inactive" and fs.activity()["TL4"] == "inactive"


def test_velocity_limit_then_breakdown_give_4_19_and_4_20():
    fs = conveying_set()
    fs.step(Z4, Z4, Z4, 0.0, DT)
    v = np.full(4, 1.95)
    f = np.array([0.0, 0.4, 0.0, 0.0])  # operator force: IM accelerates everything
    fs.step(Z4, v, f, DT, DT)
    assert np.array_equal(fs.T, SEED_T_4_19)  # (4.19): VL1 first, IM on standby
    assert fs.activity()["IM"] == "standby" and fs.activity()["VL1"] == "active"
    name = fs.breakdown(3)
    assert name == "TL4"
    fs.step(Z4, v, f, 2 * DT, DT)
    assert np.array_equal(fs.T, SEED_T_4_20)  # (4.20): TL4, VL1, grasp1, RC
    assert fs.activity()["grasp2"] == "standby"
    # (4.31): the references realise the functions' inputs; the broken joint gets 0
    a = fs.step(Z4, v, f, 3 * DT, DT)
    assert a[3] == pytest.approx(0.0, abs=1e-12)
    assert a[0] == pytest.approx(fs.function("VL1").gain_1_s * (1.875 - 1.95), rel=1e-9)


def test_references_solve_T_a_equals_u_4_31():
    fs = FunctionSet([SpringCoupling("sc", [1, -1], priority=1, stiffness=20.0, damping=0.8, mass=0.5),
                      VelocityControl("vc", [1, 1], priority=2, gain_1_s=10.0, v_ref=0.3)], 2)
    x = np.array([0.1, -0.05])
    v = np.array([0.2, 0.0])
    a = fs.step(x, v, np.zeros(2), 0.0, DT)
    u = np.array([(-20.0 * 0.15 - 0.8 * 0.2) / 0.5, 10.0 * (0.3 - 0.2)])
    assert np.allclose(fs.T @ a, u, atol=1e-12)


def test_rank_deficient_set_is_refused():
    with pytest.raises(FunctionSetError, match=r"rank 1 < 2"):
        FunctionSet([VelocityControl("a", [1, 1], priority=1, gain_1_s=1.0),
                     VelocityControl("b", [2, 2], priority=2, gain_1_s=1.0)], 2)
    with pytest.raises(FunctionSetError, match=r"rank 1 < 2"):
        FunctionSet([VelocityControl("a", [1, 1], priority=1, gain_1_s=1.0)], 2)


def test_dependent_and_excess_functions_go_standby():
    fs = FunctionSet([VelocityControl("a", [1, 1], priority=1, gain_1_s=1.0),
                      VelocityControl("b", [2, 2], priority=2, gain_1_s=1.0),  # dependent on a (4.16)
                      VelocityControl("c", [1, -1], priority=3, gain_1_s=1.0),
                      VelocityControl("d", [1, 0], priority=4, gain_1_s=1.0)], 2)  # beyond 2 DOF (4.17)
    assert fs.selected == ["a", "c"]
    assert fs.activity() == {"a": "active", "b": "standby", "c": "active", "d": "standby"}
    with pytest.raises(FunctionSetError, match="standby"):
        FunctionSet([VelocityControl("a", [1, 1], priority=1, gain_1_s=1.0),
                     VelocityControl("c", [1, -1], priority=3, gain_1_s=1.0),
                     VelocityControl("d", [1, 0], priority=4, gain_1_s=1.0)], 2, strict=True)


def test_bad_functions_named():
    with pytest.raises(FunctionSetError, match="row has 3 entries"):
        FunctionSet([VelocityControl("a", [1, 1, 0], priority=1, gain_1_s=1.0)], 2)
    with pytest.raises(FunctionSetError, match="unique"):
        FunctionSet([VelocityControl("a", [1, 1], priority=1, gain_1_s=1.0), VelocityControl("a", [1, -1], priority=2, gain_1_s=1.0)], 2)
    with pytest.raises(ValueError, match="all zeros"):
        VelocityControl("z", [0, 0], priority=1, gain_1_s=1.0)
    with pytest.raises(ValueError, match="one real motor"):
        TorqueLimit("t", [1, 1], priority=1, tau_max_Nm=1.0)


def test_torque_limit_saturates_joint_torque():
    # a stiff coupling asks a large acceleration of joint 0; the torque limit caps m a at 0.5 N.m
    m = 0.01
    fs = FunctionSet([TorqueLimit("TL0", [1, 0], priority=1, tau_max_Nm=0.5, mass=m),
                      RigidCoupling("rc", [1, -1], priority=2, stiffness=600.0, damping=10.0, cutoff_rad_s=100.0, mass=2 * m),
                      VelocityControl("vc", [1, 1], priority=3, gain_1_s=5.0)], 2, inertia_n=[m, m])
    a = fs.step(np.array([0.1, 0.0]), np.zeros(2), np.zeros(2), 0.0, DT)
    assert fs.activity()["TL0"] == "active" and fs.activity()["vc"] == "standby"
    assert abs(m * a[0]) == pytest.approx(0.5, rel=1e-9)


SET_TOML = """
[set]
joints = 4
inertia_n = [2.0, 2.0, 2.0, 2.0]
[[function]]
name = "grasp1"
type = "grasp"
priority = 13
row = [1, -1, 0, 0]
mass = 2.0
force_gain = 1.0
force_cmd = 2.0
[[function]]
name = "grasp2"
type = "grasp"
priority = 14
row = [0, 0, 1, -1]
mass = 2.0
force_gain = 1.0
force_cmd = 2.0
[[function]]
name = "RC"
type = "rigid_coupling"
priority = 15
row = [1, 1, -1, -1]
mass = 2.0
stiffness = 600.0
damping = 70.0
cutoff_rad_s = 100.0
[[function]]
name = "IM"
type = "inertia_manipulation"
priority = 16
row = [1, 1, 1, 1]
mass = 2.0
force_gain = 1.0
[[function]]
name = "VL1"
type = "velocity_limit"
priority = 5
row = [1, 0, 0, 0]
mass = 2.0
v_limit = 2.0
"""


def test_toml_set(tmp_path):
    fs = load_function_set(SET_TOML)
    fs.step(Z4, Z4, Z4, 0.0, DT)
    assert np.array_equal(fs.T, SEED_T_4_18)
    p = tmp_path / "set.toml"
    p.write_text(SET_TOML)
    fs2 = load_function_set(p)
    fs2.step(Z4, Z4, Z4, 0.0, DT)
    fs2.step(Z4, np.full(4, 1.95), np.array([0, 0.4, 0, 0]), DT, DT)
    assert np.array_equal(fs2.T, SEED_T_4_19)


def test_toml_errors_say_where(tmp_path):
    with pytest.raises(FunctionSetError, match=r"line \d+"):
        load_function_set("[set]\njoints = 4\n[[function]]\nname = \n")
    with pytest.raises(FunctionSetError, match=r"function #1.*unknown type 'springy'"):
        load_function_set("[set]\njoints = 2\n[[function]]\nname='a'\ntype='springy'\npriority=1\nrow=[1,1]\n")
    with pytest.raises(FunctionSetError, match=r"function #1.*missing key 'row'"):
        load_function_set("[set]\njoints = 2\n[[function]]\nname='a'\ntype='free'\npriority=1\n")
    with pytest.raises(FunctionSetError, match=r"bad or missing parameter"):
        load_function_set("[set]\njoints = 2\n[[function]]\nname='a'\ntype='velocity_control'\npriority=1\nrow=[1,1]\ngian_1_s=3\n")
    with pytest.raises(FunctionSetError, match=r"cannot read"):
        load_function_set(tmp_path / "missing.toml")
    with pytest.raises(FunctionSetError, match=r"rank 1 < 2"):
        load_function_set("[set]\njoints = 2\n[[function]]\nname='a'\ntype='velocity_control'\npriority=1\nrow=[1,1]\ngain_1_s=3\n")


from hypothesis import given, settings, strategies as st  # noqa: E402


@settings(max_examples=60, deadline=None)
@given(st.integers(2, 5).flatmap(lambda m: st.tuples(
    st.just(m),
    st.lists(st.lists(st.sampled_from([-1.0, 0.0, 1.0]), min_size=m, max_size=m), min_size=1, max_size=2 * m),
    st.lists(st.integers(0, m - 1), max_size=3),
)))
def test_any_set_gives_rank_M_or_a_clear_error(case):
    """Random sets of sum/difference rows and limit activations: never a singular inverse (4.16, 4.17, 4.32)."""
    m, rows, limited = case
    funcs = [VelocityControl(f"f{k}", r, priority=10 + k, gain_1_s=2.0) for k, r in enumerate(rows) if any(r)]
    e = np.eye(m)
    funcs += [TorqueLimit(f"TL{j}", e[j], priority=1 + j, tau_max_Nm=0.0 if j in limited else 1e9) for j in range(m)]
    try:
        fs = FunctionSet(funcs, m)
    except FunctionSetError as err:
        assert "rank" in str(err) and f"< {m} DOF" in str(err)
        return
    rng = np.random.default_rng(len(rows))
    for k in range(3):
        a = fs.step(rng.normal(size=m), rng.normal(size=m), rng.normal(size=m), k * DT, DT)
        assert np.all(np.isfinite(a))
        assert np.linalg.matrix_rank(fs.T) == m  # the selection always has rank M
        assert len(fs.selected) == m
        for j in limited:  # a broken-down joint is never asked to accelerate
            if fs.activity()[f"TL{j}"] == "active":
                assert a[j] == pytest.approx(0.0, abs=1e-9)
