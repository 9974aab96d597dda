"""The seed's flywheel experiment (thesis 5.9.1) against the simulator, and its figures of merit.

Host law (joint = motor, gear 1), every host cycle t_k, with the trajectory
starting at ``start_s``:

    omega_cmd(t) = vel_target * min(t / ramp_s, 1)         (0 -> 40 rad/s in 5 s, then hold)
    theta_cmd(t) = integral of omega_cmd
    acc_ref      = alpha_cmd + kv * (omega_cmd - omega_hat) + kp * (theta_cmd - theta_hat)

kp = 20 1/s^2 as in the seed; kv (the seed's k_v, varied there) defaults to 10
1/s. theta_hat and omega_hat are what the drive reports over the bus
(PosCounts, MotorVel from the velocity method under test); the drive's
disturbance observer (cutoff G_dis) and velocity filter (G_v) run inside the
firmware core. A 0.2 N m disturbance is added at the amplifier input for
0.5 s at 7 s.

Reading of "PD velocity control" in the seed: P on the position error and D
on the velocity error of the ramp trajectory (a velocity-only law has no
second gain to call k_v).

Figures of merit, from the simulator's ground truth (pybullet's wheel speed),
not from the drive's estimate:
* ``vel_err_rms_rad_s`` over [0.4 ramp_s, 7) s = [2, 7) s (ramp after its start transient, and hold);
* ``dist_err_max_rad_s`` and ``dist_err_rms_rad_s`` over [7, 8.5) s (recovery);
* ``cur_hf_rms_A``: RMS of the applied current above 50 Hz (10 kHz record) during
  the hold [ramp_s + 0.5, 7) s = [5.5, 7) s - the seed's audible noise; ``cur_hf_peak_hz`` its largest
  spectral line;
* ``stable``: velocity error below 5 rad/s everywhere after 1 s.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from acceldrive.sim.faults import Fault, FaultSchedule
from acceldrive.sim.harness import RunResult, run_rig
from acceldrive.sim.minihost import JointFeedback
from acceldrive.sim.rig import Rig, load_rig
from acceldrive.sim.sim import SimOptions

VEL_METHODS = {"M": 0, "T": 1, "MT": 2, "S": 3}


@dataclass(frozen=True)
class FlywheelSpec:
    kp_1_s2: float = 20.0
    kv_1_s: float = 10.0
    vel_target_rad_s: float = 40.0
    ramp_s: float = 5.0
    disturbance_Nm: float = 0.2
    disturbance_start_s: float = 7.0
    disturbance_duration_s: float = 0.5
    duration_s: float = 10.0
    start_s: float = 0.0

    @classmethod
    def from_rig(cls, rig: Rig, **over: float) -> "FlywheelSpec":
        keys = cls.__dataclass_fields__.keys()
        vals = {k: float(v) for k, v in rig.extra.items() if k in keys}
        vals.update(over)
        return cls(**vals)

    @property
    def hf_window_s(self) -> tuple[float, float]:
        """Window for the current's high-frequency content: the hold before the disturbance."""
        return self.start_s + self.ramp_s + 0.5, self.disturbance_start_s

    def command(self, t: np.ndarray | float) -> tuple[Any, Any, Any]:
        """(theta_cmd rad, omega_cmd rad/s, alpha_cmd rad/s^2) at time t."""
        tau = np.clip(np.asarray(t, dtype=float) - self.start_s, 0.0, None)
        a = self.vel_target_rad_s / self.ramp_s
        ramp = tau < self.ramp_s
        omega = np.where(ramp, a * tau, self.vel_target_rad_s)
        theta = np.where(ramp, 0.5 * a * tau ** 2, 0.5 * a * self.ramp_s ** 2 + self.vel_target_rad_s * (tau - self.ramp_s))
        alpha = np.where(ramp & (np.asarray(t) >= self.start_s), a, 0.0)
        return theta, omega, alpha


def flywheel_law(spec: FlywheelSpec):
    def law(t_s: float, fb: list[JointFeedback]) -> list[float]:
        theta, omega, alpha = spec.command(t_s)
        f = fb[0]
        return [float(alpha + spec.kv_1_s * (omega - f.vel_rad_s) + spec.kp_1_s2 * (theta - f.pos_rad))]
    return law


def run_flywheel(method: str, g_rad_s: float, spec: FlywheelSpec | None = None, *, rig: Rig | None = None,
                 record_path: Path | None = None, progress: bool | None = None,
                 video_path: Path | None = None) -> tuple[dict[str, Any], RunResult]:
    """One run of 5.9.1 with velocity method ``method`` and G_v = G_dis = ``g_rad_s``; (metrics, result).
    ``video_path``: also an H.264 mp4 of the run (SimOptions.video_path)."""
    rig = rig or load_rig("flywheel")
    spec = spec or FlywheelSpec.from_rig(rig)
    faults = FaultSchedule([Fault("disturbance", spec.disturbance_start_s, spec.disturbance_duration_s, joint=0,
                                  torque_Nm=spec.disturbance_Nm)])
    # set over the bus by the host, as an operator would: velocity method and both cutoffs
    params = {rig.joints[0].node: {"vel_method": VEL_METHODS[method], "vel_filter_cutoff_rad_s": g_rad_s,
                                   "dob_cutoff_rad_s": g_rad_s}}
    opts = SimOptions(trace=True, trace_fast=True, progress=progress, video_path=video_path)
    res = run_rig(rig, flywheel_law(spec), spec.duration_s, options=opts, faults=faults, params=params,
                  record_path=record_path)
    return flywheel_metrics(res, spec, rig), res


def flywheel_metrics(res: RunResult, spec: FlywheelSpec, rig: Rig) -> dict[str, Any]:
    tr = res.trace
    t = tr["t_s"]
    vel = tr["vel_rad_s"][:, 0]
    _, omega_cmd, _ = spec.command(t)
    err = vel - omega_cmd
    d0 = spec.disturbance_start_s
    w0, w1 = spec.hf_window_s
    hold = (t >= spec.start_s + 0.4 * spec.ramp_s) & (t < d0)
    rec = (t >= d0) & (t < d0 + 1.5)
    after1 = t >= 1.0
    out: dict[str, Any] = {
        "vel_err_rms_rad_s": float(np.sqrt(np.mean(err[hold] ** 2))) if hold.any() else None,
        "vel_err_max_rad_s": float(np.max(np.abs(err[hold]))) if hold.any() else None,
        "dist_err_max_rad_s": float(np.max(np.abs(err[rec]))) if rec.any() else None,
        "dist_err_rms_rad_s": float(np.sqrt(np.mean(err[rec] ** 2))) if rec.any() else None,
        "stable": bool(np.all(np.abs(err[after1]) < 5.0)) if after1.any() else None,
        "final_vel_rad_s": float(vel[-1]),
    }
    if "fast_cur_A" in tr:
        cur = tr["fast_cur_A"][:, 0]
        dt = rig.physics.dt_s
        tf = (np.arange(cur.size) + 1) * dt
        win = (tf >= w0) & (tf < w1)
        if win.sum() > 100:
            seg = cur[win] - np.mean(cur[win])
            spec_ = np.fft.rfft(seg * np.hanning(seg.size))
            freqs = np.fft.rfftfreq(seg.size, dt)
            full = np.fft.rfft(seg)
            hf = freqs >= 50.0
            # Parseval on the unwindowed segment: RMS of the part above 50 Hz
            power = np.abs(full) ** 2
            out["cur_hf_rms_A"] = float(np.sqrt(2 * power[hf].sum()) / seg.size)
            out["cur_hf_peak_hz"] = float(freqs[hf][np.argmax(np.abs(spec_[hf]))])
            out["cur_rms_A"] = float(np.sqrt(np.mean(seg ** 2)))
    return out


# ---- bilateral pair (thesis chapter 3, Table 3.1) ------------------------------------------------------------
BILAT_GEAR = 33.0  # Table 3.1
BILAT_J_KGM2 = 0.00535  # Table 3.1, at the reducer output


def bilateral_law(kp_1_s2: float = 400.0, kv_1_s: float = 40.0, kf: float = 1.0):
    """Acceleration-based bilateral control in common/differential modes (thesis 3.2-3.5):

        x_c = (x_m + x_s) / 2, x_d = (x_m - x_s) / 2      (modes; F = external torque on each joint)
        acc_c = kf (F_m + F_s) / (2 J)                      (force: action = reaction, F_m + F_s -> 0)
        acc_d = -kp x_d - kv dx_d/dt                        (position: x_m -> x_s)
        acc_m = acc_c + acc_d, acc_s = acc_c - acc_d
    F from the drives' reaction-torque estimates (motor side, load positive): F = -tau_reac * gear.
    """
    def law(t: float, fb: list[JointFeedback]) -> list[float]:
        m, s = fb
        f_m, f_s = -m.tau_reac_Nm * BILAT_GEAR, -s.tau_reac_Nm * BILAT_GEAR
        acc_c = kf * (f_m + f_s) / (2 * BILAT_J_KGM2)
        acc_d = -kp_1_s2 * (m.pos_rad - s.pos_rad) / 2 - kv_1_s * (m.vel_rad_s - s.vel_rad_s) / 2
        return [acc_c + acc_d, acc_c - acc_d]
    return law


def run_bilateral(duration_s: float = 2.0, record_path: Path | None = None,
                  video_path: Path | None = None) -> tuple[dict[str, Any], RunResult]:
    """The bilateral pair under ``bilateral_law``; ``video_path``: also an H.264 mp4 of the run."""
    rig = load_rig("bilateral")
    res = run_rig(rig, bilateral_law(), duration_s, options=SimOptions(trace=True, progress=False,
                                                                       video_path=video_path),
                  record_path=record_path)
    tr = res.trace
    t, q = tr["t_s"], tr["pos_rad"]
    f = -tr["drive_tau_reac_Nm"] * BILAT_GEAR
    late = t > duration_s - 0.3
    metrics = {
        "position_error_max_rad": float(np.max(np.abs(q[:, 0] - q[:, 1]))),
        "slave_final_rad": float(q[-1, 1]), "master_final_rad": float(q[-1, 0]),
        "force_master_Nm": float(f[late, 0].mean()), "force_slave_Nm": float(f[late, 1].mean()),
        "force_sum_Nm": float((f[late, 0] + f[late, 1]).mean()),
    }
    return metrics, res


# ---- force sensing (thesis 5.9.2) ----------------------------------------------------------------------------
# Shaft micro-oscillation of 5.7.1 (assumption: the seed gives no size): 0.6 counts of the 8100 pulse/rev
# encoder peak, 1.16e-4 rad at the motor = 3.5 urad at the joint, at 230 Hz - enough to toggle one edge of the
# coarse encoder wherever the arm comes to rest (peak-to-peak 1.2 counts), 6 counts of the fine one.
FS_MICRO_AMP_RAD = 0.6 * 2.0 * np.pi / (4 * 8100)
FS_MICRO_FREQ_HZ = 230.0
# A_max of eq. 5.42-5.49 for this experiment: the largest motor-side acceleration of the touching motion,
# measured on the 81000 pulse/rev run (0.3-0.55 s, 1 ms differences): 25 rad/s^2 -> n_opt = 28 samples at
# 8100 pulses/rev. The bilateral rig's 2000 rad/s^2 (n_opt = 4) turned the S method's compulsory
# measurement into a 4-sample M method between alterations during the slow approach.
FS_MAX_ACC_RAD_S2 = 25.0


def run_force_sensing(method: str, pulses_per_rev: int, duration_s: float = 2.0,
                      approach_rad_s: float = 0.1, *, micro_amp_rad: float = FS_MICRO_AMP_RAD,
                      micro_freq_hz: float = FS_MICRO_FREQ_HZ, drive: dict[str, float] | None = None,
                      cutoff_rad_s: float = 500.0) -> dict[str, Any]:
    """Thesis 5.9.2 on the bilateral rig's slave arm: compliance control moves it slowly into its post.

    The arm starts at 0.25 rad, its position command rises at ``approach_rad_s`` (a slow touching motion,
    where encoder quantisation matters) to 0.45 rad at 2 s; the post stops it at about 0.28 rad. Impedance
    law: J a = J (kp e - kv v) - F_reac, so at rest it presses with F = J kp e (0.00535 x 400 x 0.17 = 0.36 N m).
    ``micro_amp_rad`` (motor side, at ``micro_freq_hz``): the shaft's minute oscillation (5.7.1: "mainly due
    to the noise in motor input current"), the same physical motion whatever the encoder. ``drive``: drive
    parameters over the experiment's (e.g. vel_s_min_window_samples); observer, reaction and velocity
    filter cut-offs ``cutoff_rad_s``.
    Reported, joint side, noise = deviation from the 20 ms moving average (what is above ~50 Hz):
    during the slow approach [0.35, 0.55) s (``reac_noise_moving_Nm``) and while pressing, the last 0.5 s
    but its last 20 ms (``reac_noise_pressing_Nm``: the thesis's Fig. 5-25 compares the force while pressing); and the mean
    and spread while pressing. The seed compares an 8100 pulse/rev encoder under S and M with M on 81000."""
    rig = load_rig("bilateral")
    joints = []
    for j in rig.joints:
        enc = replace(j.encoder, pulses_per_rev=pulses_per_rev, micro_amp_rad=micro_amp_rad,
                      micro_freq_hz=micro_freq_hz if micro_amp_rad else 0.0)
        params = dict(j.drive, enc_counts_per_rev=enc.counts_per_rev, vel_method=VEL_METHODS[method],
                      dob_cutoff_rad_s=cutoff_rad_s, reac_cutoff_rad_s=cutoff_rad_s,
                      vel_filter_cutoff_rad_s=cutoff_rad_s, max_acc_rad_s2=FS_MAX_ACC_RAD_S2)
        params.update(drive or {})
        start = 0.25 if j.name == "slave_joint" else 0.0
        joints.append(replace(j, encoder=enc, drive=params, initial_pos_rad=start))
    rig = replace(rig, joints=tuple(joints), external_forces=())

    def press(t: float, fb: list[JointFeedback]) -> list[float]:
        m, s = fb
        q_ref = min(0.5, 0.25 + approach_rad_s * t)
        f_reac = s.tau_reac_Nm * BILAT_GEAR
        return [-400.0 * m.pos_rad - 40.0 * m.vel_rad_s,
                400.0 * (q_ref - s.pos_rad) - 40.0 * s.vel_rad_s - f_reac / BILAT_J_KGM2]

    res = run_rig(rig, press, duration_s, options=SimOptions(trace=True, progress=False))
    tr = res.trace
    t = tr["t_s"]
    reac_all = tr["drive_tau_reac_Nm"][:, 1] * BILAT_GEAR
    moving = (t >= 0.35) & (t < 0.55)
    win = t > duration_s - 0.5
    k = 20  # host cycles: 20 ms
    hf = reac_all - np.convolve(reac_all, np.ones(k) / k, mode="same")
    pressing = win & (t < t[-1] - k * rig.host_period_s)  # the moving average is not defined near the end
    return {"method": method, "pulses_per_rev": pulses_per_rev, "micro_amp_rad": micro_amp_rad,
            "reac_noise_moving_Nm": float(np.std(hf[moving])),
            "reac_noise_pressing_Nm": float(np.std(hf[pressing])),
            "approach_vel_rad_s": float(tr["vel_rad_s"][moving, 1].mean()),
            "reac_mean_pressing_Nm": float(reac_all[win].mean()), "reac_std_pressing_Nm": float(reac_all[win].std()),
            "applied_pressing_Nm": float(tr["tau_joint_Nm"][win, 1].mean()),
            "slave_rad": float(tr["pos_rad"][-1, 1]), "trace": tr}
