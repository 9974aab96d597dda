"""Incremental quadrature encoder at the motor shaft, for a bank of joints.

Equations (per joint, every physics step):

    theta_motor_rad = gear_ratio * theta_joint_rad                          (motor side)
    theta_seen_rad  = theta_motor_rad
                      + scale_error_rad * sin(scale_harmonic * theta_motor_rad + scale_phase_rad)
                      + micro_amp_rad * sin(2 pi micro_freq_hz * t_s + micro_phase_rad)
    counts          = floor(theta_seen_rad * counts_per_rev / (2 pi)) + offset_counts

``counts_per_rev = 4 * pulses_per_rev`` (x4 quadrature decoding: every edge of
channels A and B is a count). The floor is the quantisation of a real counter:
the count changes exactly when the shaft crosses an edge.

* Scale non-uniformity: the code-wheel lines are not evenly spaced; modelled
  as a position error periodic in the shaft angle (harmonic 1 = eccentricity).
* Shaft micro-oscillation: a small vibration of the shaft relative to the
  load (bearing play, structure), which makes counts toggle at standstill.
* Missing / extra counts (encoder faults): ``offset_counts`` jumps by a given
  number of counts when a fault is injected (a burst of lost or spurious
  edges); ``miss_probability`` drops each count change with that probability
  (a dirty disc), from a seeded generator so runs repeat exactly.

Reading of an ambiguity: the seed's "pulse per revolution" (500 for the
HEDS 5540) is per channel, so x4 decoding gives 2000 counts per revolution, the
protocol's ``enc_counts_per_rev`` default.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

TWO_PI: float = 2.0 * np.pi


@dataclass(frozen=True)
class EncoderParams:
    pulses_per_rev: int = 500  # per channel; counts_per_rev = 4x
    scale_error_rad: float = 0.0  # amplitude of the line-position error, motor side
    scale_harmonic: int = 1  # periods of the error per revolution
    scale_phase_rad: float = 0.0
    micro_amp_rad: float = 0.0  # shaft micro-oscillation amplitude, motor side
    micro_freq_hz: float = 0.0
    micro_phase_rad: float = 0.0
    miss_probability: float = 0.0  # per count change, 0..1

    @property
    def counts_per_rev(self) -> int:
        return 4 * self.pulses_per_rev


class EncoderBank:
    """Encoders of ``n`` joints, vectorised."""

    def __init__(self, params: list[EncoderParams], gear_ratio: np.ndarray, seed: int = 0) -> None:
        self.n = len(params)
        self.gear_ratio = np.asarray(gear_ratio, dtype=np.float64)
        self.counts_per_rad = np.array([p.counts_per_rev / TWO_PI for p in params])
        self.scale_err = np.array([p.scale_error_rad for p in params])
        self.scale_harm = np.array([float(p.scale_harmonic) for p in params])
        self.scale_phase = np.array([p.scale_phase_rad for p in params])
        self.micro_amp = np.array([p.micro_amp_rad for p in params])
        self.micro_w = np.array([TWO_PI * p.micro_freq_hz for p in params])
        self.micro_phase = np.array([p.micro_phase_rad for p in params])
        self.miss_p = np.array([p.miss_probability for p in params])
        self._any_scale = bool(np.any(self.scale_err))
        self._any_micro = bool(np.any(self.micro_amp))
        self._any_miss = bool(np.any(self.miss_p))
        self.counts_per_rad_gear = self.counts_per_rad * self.gear_ratio
        self.offset_counts = np.zeros(self.n, dtype=np.int64)
        self._any_offset = False
        self._stuck = np.zeros(self.n, dtype=bool)  # fault: counter frozen
        self._any_stuck = False
        self._rng = np.random.default_rng(seed)
        self._last_raw: np.ndarray | None = None
        self._last_out = np.zeros(self.n, dtype=np.int64)

    def counts(self, joint_pos_rad: np.ndarray, t_s: float) -> np.ndarray:
        """Counter values (int64) for joint positions ``joint_pos_rad`` at time ``t_s``."""
        if not (self._any_scale or self._any_micro or self._any_miss or self._any_offset or self._any_stuck):
            # fast path: the ideal counter (one multiply, one floor)
            out = np.floor(joint_pos_rad * self.counts_per_rad_gear).astype(np.int64)
            self._last_out = out  # a stuck fault freezes the last value
            return out
        theta = self.gear_ratio * joint_pos_rad
        if self._any_scale:
            theta = theta + self.scale_err * np.sin(self.scale_harm * theta + self.scale_phase)
        if self._any_micro:
            theta = theta + self.micro_amp * np.sin(self.micro_w * t_s + self.micro_phase)
        raw = np.floor(theta * self.counts_per_rad).astype(np.int64)  # theta is motor side already
        if self._any_miss and self._last_raw is not None:
            change = raw - self._last_raw
            moved = change != 0
            if np.any(moved):
                drop = moved & (self._rng.random(self.n) < self.miss_p)
                self.offset_counts -= np.where(drop, change, 0)
        self._last_raw = raw
        out = raw + self.offset_counts
        if self._any_stuck:
            out = np.where(self._stuck, self._last_out, out)
        self._last_out = out
        return out

    @property
    def stuck(self) -> np.ndarray:
        return self._stuck

    @stuck.setter
    def stuck(self, value: np.ndarray) -> None:
        self._stuck = np.asarray(value, dtype=bool)
        self._any_stuck = bool(self._stuck.any())

    def inject_counts(self, joint: int, delta_counts: int) -> None:
        """Fault: ``delta_counts`` spurious (positive) or lost (negative) counts on ``joint``."""
        self.offset_counts[joint] += int(delta_counts)
        self._any_offset = bool(self.offset_counts.any())
