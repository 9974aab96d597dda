"""[physics] rotor_model: "child_link" (default) against "rotor_body" (a geared rotor link on the parent side)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pybullet as p
import pytest

from acceldrive.sim.rig import RigError, load_rig
from acceldrive.sim.world import ROTOR_SUFFIX, PhysicsWorld


def _with_model(rig, model: str):
    return dataclasses.replace(rig, physics=dataclasses.replace(rig.physics, rotor_model=model))


def _world(rig, model: str) -> PhysicsWorld:
    return PhysicsWorld(_with_model(rig, model), p.connect(p.DIRECT))


def _sine_run(world: PhysicsWorld, amp_Nm: float, steps: int) -> np.ndarray:
    qs = []
    for i in range(steps):
        world.apply_torques(np.full(len(world.driven), amp_Nm * math.sin(2 * math.pi * 5.0 * i * 1e-4)))
        world.step()
        qs.append(world.joint_state()[0])
    p.disconnect(world.client)
    return np.array(qs)


def test_default_is_child_link_and_a_bad_value_names_the_field(tmp_path):
    for name in ("flywheel", "bilateral", "biped2d", "biped3d"):
        assert load_rig(name).physics.rotor_model == "child_link"
    src = load_rig("flywheel").toml_path
    bad = tmp_path / "flywheel.toml"
    bad.write_text(src.read_text().replace("[physics]", '[physics]\nrotor_model = "armature"', 1)
                   .replace('urdf = "flywheel.urdf"', f'urdf = "{src.parent / "flywheel.urdf"}"'))
    with pytest.raises(RigError, match=r"physics\.rotor_model.*'armature'"):
        load_rig(bad)


def test_fixed_base_bilateral_moves_the_same_with_either_model():
    # master and slave arms (N = 33) under the same 5 Hz torque for 0.3 s, the slave reaching its post:
    # with the parent fixed both models put N^2 J on the joint, so the motions agree to 1e-9 rad
    rig = load_rig("bilateral")
    a = _sine_run(_world(rig, "child_link"), 0.3, 3000)
    b = _sine_run(_world(rig, "rotor_body"), 0.3, 3000)
    assert np.ptp(a, axis=0).min() > 0.2  # rad: both joints really moved
    assert np.abs(a - b).max() < 1e-9


def test_rotor_spins_at_gear_ratio_times_the_joint():
    rig = load_rig("bilateral")
    w = _world(rig, "rotor_body")
    for _ in range(500):
        w.apply_torques(np.array([0.05, 0.0]))
        w.step()
    k = w.joint_index[rig.joints[0].name]
    r = w.joint_index[rig.joints[0].name + ROTOR_SUFFIX]
    v_joint = p.getJointState(w.body, k, physicsClientId=w.client)[1]
    v_rotor = p.getJointState(w.body, r, physicsClientId=w.client)[1]
    p.disconnect(w.client)
    assert abs(v_joint) > 0.1  # rad/s
    assert v_rotor == pytest.approx(33.0 * v_joint, rel=1e-6)


def _stance_hip_inertia_motor_side(model: str) -> float:
    """biped2d standing on both feet under a joint PD hold; a 0.5 N m hip step for 2 ms on top of the held
    torques (same saved state without the step as the baseline): J = dtau / dq'' at the joint, / N^2."""
    rig = load_rig("biped2d")
    w = _world(rig, model)
    c = w.client
    q0 = np.array([j.initial_pos_rad for j in rig.joints])
    for _ in range(2000):  # 0.2 s settling on the ground
        q, v = w.joint_state()
        w.apply_torques(300.0 * (q0 - q) - 3.0 * v)
        w.step()
    q, v = w.joint_state()
    hold = 300.0 * (q0 - q) - 3.0 * v
    state = p.saveState(physicsClientId=c)
    ends = []
    for dtau in (0.0, 0.5):
        p.restoreState(state, physicsClientId=c)
        tau = hold.copy()
        tau[0] += dtau  # hip_l
        for _ in range(20):
            w.apply_torques(tau)
            w.step()
        ends.append(w.joint_state()[0][0])
    p.disconnect(c)
    acc = 2.0 * (ends[1] - ends[0]) / 0.002 ** 2
    return 0.5 / acc / rig.joints[0].motor.gear_ratio ** 2


def test_stance_hip_sees_the_rotor_only_with_rotor_body():
    rotor = 1.34e-5 + 0.079e-4  # kg m^2, biped2d.toml rotor + gear, motor side
    assert _stance_hip_inertia_motor_side("child_link") < 0.3 * rotor  # the trunk alone (about 2.1e-6)
    assert _stance_hip_inertia_motor_side("rotor_body") > rotor  # rotor plus trunk and the leg (about 4.1e-5)
