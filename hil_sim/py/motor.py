"""Current amplifier, DC motor and gear for a bank of joints.

Equations (per joint, every physics step of dt_s):

    i_cmd_A    = cur_ref_A (+ i_dist_A injected)        held for cur_update_steps steps
                                                        (zero-order hold: the multirate case,
                                                        thesis 5.4, current reference updated
                                                        slower than the output rate)
    i_A        = clip(i_cmd_A, -i_max_A, +i_max_A)      (amplifier saturation)
    kt_Nm_A    = kt_Nm_A_nom * (1 + ripple_frac * sin(ripple_periods * theta_motor_rad))
    tau_m_Nm   = kt_Nm_A * i_A + tau_dist_Nm            (motor-side torque; disturbances injected)
    tau_f_Nm   = coulomb_Nm * tanh(omega_m / omega_stick) + viscous_Nm_s_rad * omega_m
    tau_joint  = gear_ratio * (tau_m_Nm - tau_f_Nm)     (sent to pybullet every step)

Rotor and gear inertia (J_rotor + J_gear at the motor) appear at the joint as
gear_ratio^2 * J; the rig loader adds that to the child link's inertia about
the joint axis in pybullet (a reading: it neglects the rotor's coupling with
the parent link's angular acceleration, which is 1/gear_ratio smaller).

Coulomb friction uses tanh with ``omega_stick`` (default 0.01 rad/s) instead of
sign() so that an explicit integrator does not chatter at zero speed.

Actuator breakdown (fault): the motor torque is forced to zero; the gear's
friction still acts (the joint coasts down).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class MotorParams:
    kt_Nm_A: float = 0.0603  # torque constant (Maxon RE40: 60.3 mN m/A)
    ripple_frac: float = 0.0  # torque-constant ripple amplitude, fraction of kt
    ripple_periods: int = 0  # ripple periods per motor revolution (e.g. commutator segments)
    i_max_A: float = 10.0  # amplifier current limit
    rotor_inertia_kgm2: float = 1.34e-5  # rotor, motor side (RE40: 134 g cm^2)
    gear_inertia_kgm2: float = 0.0  # gear input inertia, motor side
    gear_ratio: float = 1.0  # motor revolutions per joint revolution
    coulomb_Nm: float = 0.0  # Coulomb friction at the motor
    viscous_Nm_s_rad: float = 0.0  # viscous friction at the motor
    omega_stick_rad_s: float = 0.01  # tanh width of the Coulomb term
    cur_update_steps: int = 1  # physics steps per current-reference update

    @property
    def reflected_inertia_kgm2(self) -> float:
        """Rotor plus gear inertia seen at the joint."""
        return (self.rotor_inertia_kgm2 + self.gear_inertia_kgm2) * self.gear_ratio ** 2


class MotorBank:
    """Amplifiers and motors of ``n`` joints, vectorised."""

    def __init__(self, params: list[MotorParams]) -> None:
        self.n = len(params)
        self.kt = np.array([p.kt_Nm_A for p in params])
        self.ripple = np.array([p.ripple_frac for p in params])
        self.ripple_periods = np.array([float(p.ripple_periods) for p in params])
        self.i_max = np.array([p.i_max_A for p in params])
        self.gear = np.array([p.gear_ratio for p in params])
        self.coulomb = np.array([p.coulomb_Nm for p in params])
        self.viscous = np.array([p.viscous_Nm_s_rad for p in params])
        self.omega_stick = np.array([p.omega_stick_rad_s for p in params])
        self.update_steps = np.array([max(1, int(p.cur_update_steps)) for p in params], dtype=np.int64)
        self._any_ripple = bool(np.any(self.ripple))
        self._multirate = bool(np.any(self.update_steps > 1))
        self._held_A = np.zeros(self.n)
        self._step = 0
        self.i_A = np.zeros(self.n)  # applied current, last step
        self.tau_motor_Nm = np.zeros(self.n)
        self.tau_joint_Nm = np.zeros(self.n)
        self._neg_i_max = -self.i_max
        self._inv_stick = 1.0 / self.omega_stick
        self.i_dist_A = np.zeros(self.n)  # injected disturbance current
        self.tau_dist_Nm = np.zeros(self.n)  # injected disturbance torque, motor side
        self.broken = np.zeros(self.n, dtype=bool)  # actuator breakdown

    def torque(self, cur_ref_A: np.ndarray, joint_vel_rad_s: np.ndarray, joint_pos_rad: np.ndarray) -> np.ndarray:
        """Joint torques (N m) for this step from the drives' current references."""
        cmd = cur_ref_A + self._i_dist if self._any_dist else cur_ref_A
        if self._multirate:
            update = (self._step % self.update_steps) == 0
            self._held_A = np.where(update, cmd, self._held_A)
            cmd = self._held_A
        self._step += 1
        i = np.minimum(np.maximum(cmd, self._neg_i_max), self.i_max)
        if self._any_ripple:
            kt = self.kt * (1.0 + self.ripple * np.sin(self.ripple_periods * self.gear * joint_pos_rad))
            tau_m = kt * i
        else:
            tau_m = self.kt * i
        if self._any_tau_dist:
            tau_m = tau_m + self._tau_dist
        if self._any_broken:
            tau_m = np.where(self._broken, 0.0, tau_m)  # the motor gives nothing; friction remains
        omega_m = self.gear * joint_vel_rad_s
        tau_j = self.gear * (tau_m - self.coulomb * np.tanh(omega_m * self._inv_stick) - self.viscous * omega_m)
        self.i_A = i
        self.tau_motor_Nm = tau_m
        self.tau_joint_Nm = tau_j
        return tau_j

    # fault inputs: setting them keeps flags so that the fast path skips what is not in use
    @property
    def broken(self) -> np.ndarray:
        return self._broken

    @broken.setter
    def broken(self, value: np.ndarray) -> None:
        self._broken = np.asarray(value, dtype=bool)
        self._any_broken = bool(self._broken.any())

    @property
    def i_dist_A(self) -> np.ndarray:
        return self._i_dist

    @i_dist_A.setter
    def i_dist_A(self, value: np.ndarray) -> None:
        self._i_dist = np.asarray(value, dtype=float)
        self._any_dist = bool(self._i_dist.any())

    @property
    def tau_dist_Nm(self) -> np.ndarray:
        return self._tau_dist

    @tau_dist_Nm.setter
    def tau_dist_Nm(self, value: np.ndarray) -> None:
        self._tau_dist = np.asarray(value, dtype=float)
        self._any_tau_dist = bool(self._tau_dist.any())
