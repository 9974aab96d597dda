"""Walking on unknown ground by environmental modes (thesis 2.6, eq. 2.66-2.75, Tables 2.4-2.6).

Modes.  Contact-point quantities e_1..e_4 (forces or positions) are decomposed by the
Hadamard matrix into heaving, rolling, pitching and twisting modes:

    (2.66, 2.67)  e = H_a [e_h, e_r, e_p, e_t]^T,  H_a = [[1,1,1,1],[1,-1,1,-1],[1,1,-1,-1],[1,-1,-1,1]]
    (2.68)        H_a H_a^T = n I_n
    (2.69)        [e_h, e_r, e_p, e_t]^T = H_a^-1 e = (1/4) H_a e
    (2.70)        2-D biped: [e_h, e_p]^T = (1/2) [[1, 1], [1, -1]] [e_1, e_2]^T

Sensor order (our choice, the thesis numbers the points without naming them): in 2-D,
e_1 = toe, e_2 = heel, so a positive pitching mode is toe-up / toe-loaded; on a rigid foot
of heel-to-toe length L = 0.30 m (Table 2.4: toe 0.185 m + heel 0.115 m) the position
pitching mode P_p = (z_toe - z_heel)/2 gives the ground's pitch angle asin(2 P_p / L),
positive uphill (the sign of Table 2.7).

Phases (2.6.3, event driven): SINGLE (the swing foot searches for the ground) -> CONTACT
when the force heaving or pitching mode of the swing foot exceeds its threshold -> DOUBLE
when the force pitching mode has returned to (near) zero, the toe having landed; the
position modes are extracted then (or, with ``contact_timeout_s`` set, after that long in CONTACT:
the fallback of plain position control, whose F_p need not return to zero) -> SINGLE when the hip has
reached its endpoint.  On the simulator: acceldrive.gait.slopewalk.

Compliance on the pitching mode (contact phase):

    (2.74)  M_c q_c'' + D_c q_c' + K_c q_c = K_f F_p
    (2.75)  ankle reference; printed as "q3'_ref = -K_p3 q_c'_cmd - K_v3 q_c_cmd - q_c'_cmd",
            which mixes orders of derivative.  We read it as the (2.71) PD law on the ankle
            with its command displaced by the compliance: q3''_ref = K_p (q3_cmd + q_c - q3)
            + K_v (q3'_cmd + q_c' - q3') + q3''_cmd + q_c''.  The thigh and knee keep tracking
            their trajectory (hybrid: only the pitching mode is compliant).

Hip planning (2.6.4): during double support the hip moves above the centre of the fore
foot; its endpoint height is the waist height H_waist (Table 2.6) above the ground height
that the heaving mode P_h gives.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

import numpy as np

from acceldrive.gait.errors import InvalidParameter, require_finite, require_positive
from acceldrive.gait.params import Biped2DParams

HADAMARD_4 = np.array([[1.0, 1.0, 1.0, 1.0], [1.0, -1.0, 1.0, -1.0], [1.0, 1.0, -1.0, -1.0], [1.0, -1.0, -1.0, 1.0]])
HADAMARD_2 = np.array([[1.0, 1.0], [1.0, -1.0]])


def modes_4(e: np.ndarray) -> np.ndarray:
    """(2.69): [heaving, rolling, pitching, twisting] from four contact-point values."""
    e = np.asarray(e, dtype=float)
    if e.shape[0] != 4:
        raise InvalidParameter(f"need 4 contact-point values, got shape {e.shape}")
    return HADAMARD_4 @ e / 4.0


def contacts_from_modes_4(m: np.ndarray) -> np.ndarray:
    """(2.66): contact-point values from the four modes."""
    m = np.asarray(m, dtype=float)
    if m.shape[0] != 4:
        raise InvalidParameter(f"need 4 modes, got shape {m.shape}")
    return HADAMARD_4 @ m


def modes_2(e_toe: float | np.ndarray, e_heel: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(2.70): (heaving, pitching) of the 2-D foot."""
    e = np.array([e_toe, e_heel], dtype=float)
    m = HADAMARD_2 @ e / 2.0
    return m[0], m[1]


def pitch_angle_rad(p_pitch_m: float, foot_length_m: float = Biped2DParams().foot_length_m) -> float:
    """Ground pitch from the position pitching mode of a rigid heel-toe foot (module note)."""
    require_positive("foot_length_m", foot_length_m, "m")
    s = 2.0 * p_pitch_m / foot_length_m
    if abs(s) > 1.0:
        raise InvalidParameter(f"pitching mode {p_pitch_m} m exceeds half the foot length {foot_length_m / 2} m")
    return math.asin(s)


class Phase(enum.Enum):
    SINGLE = "single support"
    CONTACT = "contact"
    DOUBLE = "double support"


@dataclass
class PhaseEvent:
    t_s: float
    phase: Phase
    reason: str


@dataclass
class EventPhaseMachine:
    """The event-driven phase sequence of 2.6.3 for one swing foot (thresholds in N)."""

    contact_heave_N: float = 10.0
    contact_pitch_N: float = 10.0
    #: |F_p| below this with the toe carrying more than this: the toe has landed (CONTACT -> DOUBLE)
    pitch_zero_N: float = 3.0
    #: CONTACT -> DOUBLE after this long in CONTACT even if F_p has not returned to zero (None: never).
    #: Plain position control (no compliance on the pitching mode) keeps the toe pressed into a slope it
    #: does not know, so F_p need not return to zero; the walk then goes on on a timeout, reported.
    contact_timeout_s: float | None = None
    phase: Phase = Phase.SINGLE
    events: list[PhaseEvent] = field(default_factory=list)
    position_modes: tuple[float, float] | None = None  # (P_h, P_p) extracted on entering DOUBLE

    def update(self, t_s: float, f_toe_N: float, f_heel_N: float, z_toe_m: float, z_heel_m: float,
               hip_at_endpoint: bool) -> Phase:
        """Advance on the swing foot's sensor forces and contact heights; returns the phase."""
        fh, fp = modes_2(f_toe_N, f_heel_N)
        if self.phase is Phase.SINGLE and (abs(fh) > self.contact_heave_N or abs(fp) > self.contact_pitch_N):
            self._go(t_s, Phase.CONTACT, f"force modes F_h={float(fh):.1f} N, F_p={float(fp):.1f} N")
        elif self.phase is Phase.CONTACT and abs(fp) < self.pitch_zero_N and f_toe_N > self.pitch_zero_N:
            ph, pp = modes_2(z_toe_m, z_heel_m)
            self.position_modes = (float(ph), float(pp))
            self._go(t_s, Phase.DOUBLE, f"F_p={float(fp):.2f} N back to zero; P_h={float(ph):.4f} m, P_p={float(pp):.4f} m")
        elif (self.phase is Phase.CONTACT and self.contact_timeout_s is not None and self.events
              and t_s - self.events[-1].t_s >= self.contact_timeout_s):
            ph, pp = modes_2(z_toe_m, z_heel_m)
            self.position_modes = (float(ph), float(pp))
            self._go(t_s, Phase.DOUBLE, f"timeout {self.contact_timeout_s:.2f} s with F_p={float(fp):.1f} N; "
                                        f"P_h={float(ph):.4f} m, P_p={float(pp):.4f} m")
        elif self.phase is Phase.DOUBLE and hip_at_endpoint:
            self._go(t_s, Phase.SINGLE, "hip at its endpoint")
        return self.phase

    def _go(self, t_s: float, phase: Phase, reason: str) -> None:
        self.phase = phase
        self.events.append(PhaseEvent(t_s, phase, reason))


@dataclass
class PitchCompliance:
    """(2.74), integrated exactly for F_p held over one sample (zero-order hold).

    Parameters are per unit of the force feedback: K_f [rad/(N s^2)] scales F_p into the
    left side's units (M_c = 1 s^2 normalises it)."""

    m_c: float = 1.0
    d_c: float = 80.0
    k_c: float = 10.0
    k_f: float = 1.0
    dt_s: float = Biped2DParams().sampling_period_s
    q_rad: float = 0.0
    qd_rad_s: float = 0.0
    qdd_rad_s2: float = 0.0

    def __post_init__(self) -> None:
        require_positive("m_c", self.m_c, "")
        require_positive("dt_s", self.dt_s, "s")
        for n in ("d_c", "k_c", "k_f"):
            require_finite(n, getattr(self, n))
        a = np.array([[0.0, 1.0], [-self.k_c / self.m_c, -self.d_c / self.m_c]])
        b = np.array([0.0, self.k_f / self.m_c])
        # discretise with the matrix exponential (series; |a dt| is small at 1 ms)
        n = 40
        ad = np.eye(2)
        term = np.eye(2)
        bd_int = np.eye(2) * self.dt_s
        term_i = np.eye(2) * self.dt_s
        for k in range(1, n):
            term = term @ a * self.dt_s / k
            ad = ad + term
            term_i = term_i @ a * self.dt_s / (k + 1)
            bd_int = bd_int + term_i
        self._ad, self._bd = ad, bd_int @ b

    def step(self, f_pitch_N: float) -> float:
        """Advance one sample with force pitching mode F_p; returns q_c [rad]."""
        x = self._ad @ np.array([self.q_rad, self.qd_rad_s]) + self._bd * f_pitch_N
        self.q_rad, self.qd_rad_s = float(x[0]), float(x[1])
        self.qdd_rad_s2 = (self.k_f * f_pitch_N - self.d_c * self.qd_rad_s - self.k_c * self.q_rad) / self.m_c
        return self.q_rad

    def reset(self) -> None:
        self.q_rad = self.qd_rad_s = self.qdd_rad_s2 = 0.0


def ankle_acc_ref_rad_s2(q3_rad: float, qd3_rad_s: float, q3_cmd_rad: float, qd3_cmd_rad_s: float,
                         qdd3_cmd_rad_s2: float, comp: PitchCompliance | None, kp_1_s2: float = 900.0,
                         kv_1_s: float = 60.0) -> float:
    """(2.75) as read in the module note (Table 2.5 gains); ``comp=None`` is plain position control."""
    qc, qdc, qddc = (0.0, 0.0, 0.0) if comp is None else (comp.q_rad, comp.qd_rad_s, comp.qdd_rad_s2)
    return kp_1_s2 * (q3_cmd_rad + qc - q3_rad) + kv_1_s * (qd3_cmd_rad_s + qdc - qd3_rad_s) + qdd3_cmd_rad_s2 + qddc


def hip_endpoint_m(fore_foot_x_m: float, heaving_m: float, waist_height_m: float = Biped2DParams().waist_height_m
                   ) -> tuple[float, float]:
    """(2.6.4): hip endpoint above the centre of the fore foot, H_waist above the ground that P_h gives."""
    return float(fore_foot_x_m), float(heaving_m + waist_height_m)


def hip_trajectory(t_s: float, start_m: tuple[float, float], end_m: tuple[float, float],
                   t_double_s: float = Biped2DParams().t_double_s) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Hip (x, z) moving from start to the endpoint over the double support with zero end velocities
    (cosine blend, as the swing trajectories 2.31); returns (pos, vel, acc)."""
    require_positive("t_double_s", t_double_s, "s")
    t = min(max(t_s, 0.0), t_double_s)
    a = math.pi / t_double_s
    s0, s1 = np.asarray(start_m, dtype=float), np.asarray(end_m, dtype=float)
    d = s1 - s0
    return (s0 + d / 2.0 * (1.0 - math.cos(a * t)), d / 2.0 * a * math.sin(a * t), d / 2.0 * a * a * math.cos(a * t))


@dataclass
class LandingResult:
    """One heel-strike-to-flat-foot landing of the 2-D foot on a slope."""

    peak_toe_force_N: float
    pitch_estimate_rad: float | None  # from the position pitching mode on entering DOUBLE
    heave_estimate_m: float | None
    events: list[PhaseEvent]
    final_pitch_rad: float


def simulate_landing(slope_rad: float, compliance: PitchCompliance | None, duration_s: float = 1.5,
                     tilt0_rad: float = math.radians(30.0), lower_s: float = 0.5, ground_N_m: float = 2.0e4,
                     ground_Ns_m: float = 200.0, heel_load_N: float = 30.0,
                     params: Biped2DParams | None = None) -> LandingResult:
    """Toe landing of the 2-D biped's swing foot after heel contact (2.6.3, contact phase).

    The heel is on the ground at the start of a slope of ``slope_rad`` that the plan does not
    know; the foot, tilted ``tilt0_rad`` toe-up (the thesis's about 30 degrees), is lowered to
    the flat-ground command 0 rad over ``lower_s`` with a cosine profile.  The ankle is an ideal
    acceleration-controlled joint (DOB, Table 2.5) following (2.75); the ground under the toe is a
    spring-damper (``ground_N_m``, ``ground_Ns_m``), the heel carries ``heel_load_N``.  Returns
    the peak toe force and the pitch estimate of the position modes."""
    p = params or Biped2DParams()
    L = p.foot_length_m
    dt = p.sampling_period_s
    phi, phid = tilt0_rad, 0.0  # foot pitch about the heel, toe-up positive
    machine = EventPhaseMachine()
    machine.phase = Phase.CONTACT  # the heel has touched (heel load already present)
    machine.events.append(PhaseEvent(0.0, Phase.CONTACT, "heel contact"))
    if compliance is not None:
        compliance.reset()
    peak = 0.0
    f_toe = 0.0
    for i in range(int(round(duration_s / dt))):
        t = i * dt
        if t < lower_s:
            a = math.pi / lower_s
            cmd = tilt0_rad / 2.0 * (1.0 + math.cos(a * t))
            cmd_d = -tilt0_rad / 2.0 * a * math.sin(a * t)
            cmd_dd = -tilt0_rad / 2.0 * a * a * math.cos(a * t)
        else:
            cmd, cmd_d, cmd_dd = 0.0, 0.0, 0.0
        pen = L * (math.sin(slope_rad) - math.sin(phi))  # toe below the slope surface
        pen_d = -L * math.cos(phi) * phid
        f_toe = max(0.0, ground_N_m * pen + ground_Ns_m * pen_d) if pen > 0.0 else 0.0
        peak = max(peak, f_toe)
        _, f_p = modes_2(f_toe, heel_load_N)
        if compliance is not None and machine.phase is Phase.CONTACT:
            compliance.step(float(f_p))
        acc = ankle_acc_ref_rad_s2(phi, phid, cmd, cmd_d, cmd_dd, compliance, p.kp_1_s2, p.kv_1_s)
        phi, phid = phi + phid * dt + 0.5 * acc * dt * dt, phid + acc * dt
        if t >= lower_s:  # the commanded motion is over: look for the toe landing
            machine.update(t, f_toe, heel_load_N, L * math.sin(phi), 0.0, hip_at_endpoint=False)
    pm = machine.position_modes
    return LandingResult(peak, None if pm is None else pitch_angle_rad(pm[1], L),
                         None if pm is None else pm[0], machine.events, phi)
