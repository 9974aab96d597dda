"""The biped walking on the simulator over the emulated CAN bus (issue 6, step 2).

Host loop at the rig's host rate (1 kHz): the acceldrive.sim MiniHost (protocol v1 frames
only: Sync, AccRefFd, FbFd) decodes each drive's feedback into joint angle and velocity,
:class:`~acceldrive.gait.closedloop.GaitLoop` turns them into joint acceleration references
(resolved acceleration, 2.71-2.72) and the MiniHost sends them; the drives' firmware core
with its disturbance observer makes the joints acceleration-controlled.  The pattern is the
one of acceldrive.sim.harness.run_rig (lockstep, host inline in the simulator's thread,
references after this cycle's feedback), built here so the evaluation can read the
simulator's world (force sensors, trunk pose), which the controller never sees.

Start-up, the reference given to GaitLoop (:class:`StartedWalker`):

  stand   [0, t_stand): the rig's standing pose (knees 0.6 rad) held: COG reference = the COG
          of that pose, both soles down (stance left, the right sole held by the "swing" task).
  shift   [t_stand, t_stand + t_shift): COG moved by a quintic (zero velocity and acceleration
          at both ends) to the walker's COG at the start of its first double support, height to
          h_g.
  walk    then the VspWalker (from_footholds: F[1] left and F[2] right side by side where
          the feet stand, then strides) from t0 = T_single/2 of cycle 0 (first double support),
          its clock warped, t_w = t0 + s(tau): s' rises from 0 to 1 over t_ramp by the quintic
          smooth step, so the COG starts at rest; references v s', a s'^2 + v s''.

Evaluation (simulator side, not on the bus):
  ZMP     centre of pressure of the sole-corner force sensors, sum f_i p_i / sum f_i with the
          corner points' world positions (the sensors share each contact bilinearly over the
          corners, so this is the measured CoP = ZMP on flat ground).
  support polygon: during the *planned* single support, the planned stance sole's four
          corners (measured world positions); a ZMP under the swing foot (dragging foot)
          counts as outside.  Also reported with a margin.
  fall    trunk COG (pybullet's base position) below ``fall_height_m`` or tilt above ``fall_tilt_rad``.
  COG     tracking error |COG_ref - COG| from the joint feedback through the model (what the
          controller tracks), and the pybullet COG of all links against the reference moved
          into the world frame (offset fixed at start).

Gains (measured on biped3d, 1 kHz host, DOB 100 rad/s, each run standing 2 s then walking):

  Table 2.5's K_p = 900 1/s^2, K_v = 60 1/s on every task: standing, the COG error oscillates at
  about 3 Hz and grows; within 1 s the centre of pressure swings heel to toe (+-120 mm, the sole
  edges) -- 5 mm of COG error asks 4.5 m/s^2, beyond what a 0.24 m sole carries
  (g x 0.12 / 0.53 = 2.2 m/s^2), and the stance sole, assumed fixed by the controller, rocks.
  COG 100/20: oscillation at about 1.3 Hz, still growing slowly; COG 225/30 likewise.
  COG 100/40 (overdamped), trunk and swing sole 400/40: a bounded oscillation of about 2 mm
  standing (joint Coulomb friction and the unmodelled foot rocking), ZMP in the stance sole for
  about 83-86 % of single support.  These are the defaults (``kp_1_s2``, ``kv_1_s``).
  All tasks 100/20: falls in the second step (trunk tilt 0.5 rad).

Gait timing (defaults 0.8 s single + 0.4 s double support, stride 0.08 m, swing 0.04 m, h_g 0.53 m,
d 0.27 m): 20 steps 87.5 %, 40 steps 87.1 % ZMP in the stance sole, no fall.  Swing height 0.06 m:
falls in step 18.  0.6 s + 0.6 s: 91.0 % over 4 steps, falls in step 9.  d = 0: see ``params``.

What limits it (host side cannot fix): the bus carries joint states only, so the trunk's
attitude and the stance sole's rolling on its edges are not observed (no IMU, the sole force
sensors are not on the bus); the controller's COG is the kinematic one with the stance sole
assumed flat.  The CoP leaves the stance sole mostly laterally (the swing sole still loaded
early in single support, or the lateral CoP at the sole's edge).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from acceldrive.gait.biped import LEFT, RIGHT, BipedModel, from_sim_joints, to_sim_joints
from acceldrive.gait.closedloop import GaitLoop, _hull, inside_convex
from acceldrive.gait.errors import InvalidParameter
from acceldrive.gait.walker import VspWalker, WalkParams, WalkSample
from acceldrive.gait.wholebody import TaskRef, WbcGains, WholeBodyController

__all__ = ["SimWalkOptions", "SimWalkResult", "StartedWalker", "TaskGainWbc", "run_sim_walk", "standing_posture"]


def standing_posture(rig) -> np.ndarray:
    """Our 10-vector of the rig's initial joint angles."""
    return from_sim_joints({j.name: j.initial_pos_rad for j in rig.joints})


class TaskGainWbc(WholeBodyController):
    """The resolved-acceleration law of :class:`WholeBodyController` (2.71-2.72, same Jacobian, J'q'
    and damped inverse) with a gain per task row instead of one scalar, and the rows of the "swing"
    sole (5..9) scaled by ``ds_foot_scale`` while ``double_support`` is set: on the real rig the landed
    sole is on the ground, and a stiff position task on it fights the stance sole through the floor
    (a closed chain), which rocks the feet onto their edges."""

    def __init__(self, model: BipedModel, kp_1_s2: np.ndarray, kv_1_s: np.ndarray, ds_foot_scale: float = 1.0,
                 damping: float = 1e-3) -> None:
        super().__init__(model, WbcGains(float(np.max(kp_1_s2)), float(np.max(kv_1_s))), damping)
        self.kp = np.asarray(kp_1_s2, dtype=float)
        self.kv = np.asarray(kv_1_s, dtype=float)
        if self.kp.shape != (10,) or self.kv.shape != (10,) or np.any(self.kp < 0) or np.any(self.kv < 0):
            raise InvalidParameter(f"per-task gains must be 10 values >= 0, got kp {self.kp}, kv {self.kv}")
        if not 0.0 <= ds_foot_scale <= 1.0:
            raise InvalidParameter(f"ds_foot_scale must be in [0, 1], got {ds_foot_scale}")
        self.ds_foot_scale = float(ds_foot_scale)
        self.double_support = False

    def row_gains(self) -> tuple[np.ndarray, np.ndarray]:
        kp, kv = self.kp.copy(), self.kv.copy()
        if self.double_support:
            kp[5:] *= self.ds_foot_scale
            kv[5:] *= self.ds_foot_scale
        return kp, kv


def _quintic(x: float) -> tuple[float, float, float]:
    """10x^3 - 15x^4 + 6x^5 and its first two derivatives in x (x clipped to 0..1)."""
    if x <= 0.0:
        return 0.0, 0.0, 0.0
    if x >= 1.0:
        return 1.0, 0.0, 0.0
    return (x ** 3 * (10.0 - 15.0 * x + 6.0 * x * x), 30.0 * x * x * (1.0 - x) ** 2,
            60.0 * x * (1.0 - x) * (1.0 - 2.0 * x))


class StartedWalker:
    """A VspWalker preceded by standing and a COG shift, its clock ramped in (module docstring).
    Offers what GaitLoop uses of a walker: ``sample(t)`` and ``duration_s``."""

    def __init__(self, params: WalkParams, n_steps: int, stand_cog_m: np.ndarray, t_stand_s: float = 2.0,
                 t_shift_s: float = 1.5, t_ramp_s: float = 0.6) -> None:
        if n_steps < 1:
            raise InvalidParameter(f"n_steps must be >= 1, got {n_steps}")
        for name, v in (("t_stand_s", t_stand_s), ("t_shift_s", t_shift_s), ("t_ramp_s", t_ramp_s)):
            if not v > 0.0:
                raise InvalidParameter(f"{name} must be > 0 s, got {v}")
        b, L = params.half_width_m, params.stride_m
        # F[0] right behind (its swing is over before t0), F[1] left and F[2] right side by side, then strides
        F = [np.array([b, -L]), np.array([-b, 0.0]), np.array([b, 0.0])]
        for k in range(3, n_steps + 3):
            F.append(np.array([b if k % 2 == 0 else -b, (k - 2) * L]))
        self.walker = VspWalker.from_footholds(np.array(F), params, tail_cycles=2)
        self.p = params
        self.n_steps = n_steps
        self.t_stand_s, self.t_shift_s, self.t_ramp_s = t_stand_s, t_shift_s, t_ramp_s
        self.t_walk_s = t_stand_s + t_shift_s
        self.t0_w = params.t_single_s / 2.0
        s0 = self.walker.sample(self.t0_w)
        self.stand_cog_m = np.asarray(stand_cog_m, dtype=float)
        self.shift_to_m = s0.task.cog_p_m.copy()
        self._s0 = s0
        self.footholds = self.walker.footholds

    @property
    def duration_s(self) -> float:
        """Until the middle of the double support after the last planned step lands."""
        return self.t_walk_s + self._real_from_walker(self.t0_w + self.n_steps * self.p.t_cycle_s
                                                      + self.p.t_double_s / 2.0)

    def _real_from_walker(self, t_w: float) -> float:
        d = t_w - self.t0_w  # walker time after the ramp: tau - t_ramp/2
        return d + self.t_ramp_s / 2.0 if d >= self.t_ramp_s / 2.0 else self.t_ramp_s  # (inside the ramp: coarse)

    def walker_time(self, t_s: float) -> tuple[float, float, float]:
        """(t_w, s', s'') at real time t in the walk phase."""
        tau = t_s - self.t_walk_s
        T = self.t_ramp_s
        if tau >= T:
            return self.t0_w + T / 2.0 + (tau - T), 1.0, 0.0
        x = max(tau, 0.0) / T
        s = T * (2.5 * x ** 4 - 3.0 * x ** 5 + x ** 6)
        b, bd, _ = _quintic(x)
        return self.t0_w + s, b, bd / T

    def phase(self, t_s: float) -> str:
        if t_s < self.t_stand_s:
            return "stand"
        return "shift" if t_s < self.t_walk_s else "walk"

    def sample(self, t_s: float) -> WalkSample:
        s0 = self._s0
        if t_s < self.t_walk_s:
            z3 = np.zeros(3)
            if t_s < self.t_stand_s:
                p, v, a = self.stand_cog_m, z3, z3
            else:
                b, bd, bdd = _quintic((t_s - self.t_stand_s) / self.t_shift_s)
                d = self.shift_to_m - self.stand_cog_m
                p, v, a = self.stand_cog_m + b * d, bd / self.t_shift_s * d, bdd / self.t_shift_s ** 2 * d
            sw = s0.other_sole_m.copy()  # the right sole on F[2]
            task = TaskRef(cog_p_m=p.copy(), cog_v_m_s=v.copy(), cog_a_m_s2=a.copy(), swing_p_m=sw,
                           swing_v_m_s=z3.copy(), swing_a_m_s2=z3.copy())
            return replace(s0, task=task, tau_s=0.0, double_support=True)
        t_w, sd, sdd = self.walker_time(t_s)
        s = self.walker.sample(t_w)
        k = s.task
        task = TaskRef(cog_p_m=k.cog_p_m, cog_v_m_s=k.cog_v_m_s * sd, cog_a_m_s2=k.cog_a_m_s2 * sd * sd + k.cog_v_m_s * sdd,
                       swing_p_m=k.swing_p_m, swing_v_m_s=k.swing_v_m_s * sd,
                       swing_a_m_s2=k.swing_a_m_s2 * sd * sd + k.swing_v_m_s * sdd, trunk_R=k.trunk_R, swing_R=k.swing_R)
        return replace(s, task=task)

    def steps_done(self, t_s: float) -> int:
        """Footholds landed on since the walk started (F[3] is the first step)."""
        if t_s < self.t_walk_s:
            return 0
        t_w, _, _ = self.walker_time(t_s)
        p = self.p
        # the foot lands on F[c+2] at tau = T_single/2 of cycle c: F[3] at cycle 1
        return max(0, int(math.floor((t_w - p.t_single_s / 2.0) / p.t_cycle_s + 1e-9)))


@dataclass
class SimWalkOptions:
    n_steps: int = 4
    #: measured (4 steps unless said): VSP depth d = 0.27 m (WalkParams' default) 85.5 % ZMP in the stance
    #: sole, 87.5 % over 20 steps without a fall; d = 0.1 m 82.5 %; d = 0 (ZMP planned at the sole
    #: centre) 89.9 % over 4 steps but falls sideways in step 6 of 20 (tilt 0.5 rad at 11.0 s)
    params: WalkParams = field(default_factory=lambda: WalkParams(t_single_s=0.8, t_double_s=0.4, stride_m=0.08,
                                                                  swing_height_m=0.04, h_g_m=0.53, vsp_depth_m=0.27))
    #: per task row: COG (3), trunk attitude (2), swing sole (3), swing attitude (2)
    #: measured on biped3d (see the module docstring, "Gains"): Table 2.5's 900/60 on the COG rocks the
    #: standing robot heel to toe (growing 3 Hz oscillation, CoP at the sole edges within 1 s)
    kp_1_s2: tuple[float, ...] = (100.0,) * 3 + (400.0,) * 7
    kv_1_s: tuple[float, ...] = (40.0,) * 10
    ds_foot_scale: float = 1.0
    t_max_s: float | None = None  # stop the run early (simulated time)
    t_stand_s: float = 2.0
    t_shift_s: float = 1.5
    t_ramp_s: float = 0.6
    fall_height_m: float = 0.70  # trunk COG height (pybullet base position); standing 0.894 m, walking about 0.83 m
    fall_tilt_rad: float = 0.5
    load_N: float = 20.0  # a sole counts as loaded above this normal force
    zmp_margin_m: float = 0.005
    rig: str = "biped3d"
    chunk_s: float = 0.05
    flat_ground: bool = True  # keep only the rig's plane terrain


@dataclass
class SimWalkResult:
    fell: bool
    fall_time_s: float | None
    fall_reason: str
    t_end_s: float
    steps: int  # footholds landed on before the end / the fall
    stand_cog_err_max_m: float  # last second of standing, |COG_ref - COG| from the joint feedback
    stand_cog_err_rms_m: float
    walk_cog_err_max_m: float
    walk_cog_err_rms_m: float
    zmp_inside_fraction: float  # planned single support, ZMP inside the planned stance sole
    zmp_inside_margin_fraction: float  # the same with the margin
    single_support_samples: int
    min_trunk_height_m: float
    max_tilt_rad: float
    saturated_cycles: int
    missing_feedback_cycles: int
    wall_s: float
    real_time_factor: float
    summary: dict[str, Any]
    log: dict[str, np.ndarray]

    def table(self) -> str:
        rows = [("fell", f"{self.fell}" + (f" at {self.fall_time_s:.3f} s ({self.fall_reason})" if self.fell else "")),
                ("simulated time", f"{self.t_end_s:.3f} s"), ("steps landed", f"{self.steps}"),
                ("stand COG err max / rms", f"{self.stand_cog_err_max_m * 1e3:.2f} / {self.stand_cog_err_rms_m * 1e3:.2f} mm"),
                ("walk COG err max / rms", f"{self.walk_cog_err_max_m * 1e3:.2f} / {self.walk_cog_err_rms_m * 1e3:.2f} mm"),
                ("ZMP in stance sole (SS)", f"{100 * self.zmp_inside_fraction:.1f} % of {self.single_support_samples} ms"),
                ("ZMP in sole, margin", f"{100 * self.zmp_inside_margin_fraction:.1f} %"),
                ("min trunk height", f"{self.min_trunk_height_m:.4f} m"), ("max trunk tilt", f"{self.max_tilt_rad:.4f} rad"),
                ("saturated cycles", f"{self.saturated_cycles}"), ("missing feedback", f"{self.missing_feedback_cycles}"),
                ("wall / real-time factor", f"{self.wall_s:.1f} s / {self.real_time_factor:.3f}")]
        w = max(len(a) for a, _ in rows)
        return "\n".join(f"{a:<{w}s}  {b}" for a, b in rows)


def _tilt_rad(rpy: tuple[float, ...]) -> float:
    r, pch = rpy[0], rpy[1]
    return math.acos(max(-1.0, min(1.0, math.cos(r) * math.cos(pch))))


def run_sim_walk(opt: SimWalkOptions | None = None) -> SimWalkResult:
    """Stand, shift and walk ``opt.n_steps`` steps on the rig over the emulated bus (module docstring)."""
    import pybullet as pb

    from acceldrive.sim.bus import BusMode
    from acceldrive.sim.harness import host_joints, new_channel
    from acceldrive.sim.hostlink import PipeLink
    from acceldrive.sim.minihost import MiniHost
    from acceldrive.sim.rig import load_rig
    from acceldrive.sim.sim import SimOptions, Simulator

    opt = opt or SimWalkOptions()
    rig = load_rig(opt.rig)
    if opt.flat_ground:  # biped3d also carries the Table 2.3 spanner 0.85 m ahead: drop it (in memory only)
        rig = replace(rig, terrain=tuple(t for t in rig.terrain if t.kind == "plane"))
    names = [j.name for j in rig.joints]
    model = BipedModel()
    ctl = TaskGainWbc(model, np.array(opt.kp_1_s2), np.array(opt.kv_1_s), opt.ds_foot_scale)
    q_stand = standing_posture(rig)
    fk0 = model.fk(q_stand, LEFT)  # left sole flat at the origin
    stand_cog = fk0.cog_m.copy()
    # the model's world is the walker's: the left sole flat on F[1] = (-half width, 0)
    off = np.array([-opt.params.half_width_m, 0.0, 0.0])
    sw = StartedWalker(opt.params, opt.n_steps, stand_cog + off, opt.t_stand_s, opt.t_shift_s, opt.t_ramp_s)
    right_err = fk0.sole_p_m[RIGHT] + off - sw._s0.other_sole_m
    if np.max(np.abs(right_err)) > 1e-6:
        raise InvalidParameter(f"standing pose's right sole is {right_err} m off the foothold F[2]")
    loop = GaitLoop(sw, ctl, 0.0)

    client = pb.connect(pb.DIRECT)
    link = PipeLink(new_channel())
    host_bus = link.host_bus()
    sim = Simulator(rig, client, link, SimOptions(progress=False, trace_drives=False))
    world = sim.world
    sensors = world.sensors  # (_SensorModel: .cfg.name, .link, .pts)
    sole_idx = {RIGHT: next(i for i, s in enumerate(sensors) if s.cfg.name.endswith("_r")),
                LEFT: next(i for i, s in enumerate(sensors) if s.cfg.name.endswith("_l"))}
    logs: dict[str, list] = {k: [] for k in ("t", "cog_err", "stance", "ss", "zmp", "zin", "zin_m", "h", "tilt",
                                             "fz", "phase", "steps", "zmp_rel")}
    state = {"sat": 0, "fell": False, "reason": "", "t_fall": None}

    def law(t_s: float, fb) -> list[float]:
        q = from_sim_joints({n: f.pos_rad for n, f in zip(names, fb)})
        qd = from_sim_joints({n: f.vel_rad_s for n, f in zip(names, fb)})
        ctl.double_support = sw.sample(t_s).double_support
        out, s = loop.cycle(t_s, q, qd)
        state["sat"] += int(out.saturated)
        ph = sw.phase(t_s)
        # ---- evaluation, simulator side
        f = world.sensor_forces()
        pts, loads = {}, {}
        for leg in (RIGHT, LEFT):
            sm = sensors[sole_idx[leg]]
            pts[leg] = np.array([world._world_point(sm.link, tuple(pt)) for pt in sm.pts])
            loads[leg] = f[4 * sole_idx[leg]: 4 * sole_idx[leg] + 4]
        ftot = float(f.sum())
        allp = np.vstack([pts[RIGHT], pts[LEFT]])
        allf = np.concatenate([loads[RIGHT], loads[LEFT]])
        zmp = (allf @ allp[:, :2]) / ftot if ftot > 1e-6 else np.array([np.nan, np.nan])
        ss = ph == "walk" and not s.double_support
        zin = zin_m = False
        if ss and ftot > 1e-6:
            st = loop.stance
            poly = _corners_hull(pts[st][:, :2])
            zin = inside_convex(zmp, poly)
            zin_m = inside_convex(zmp, poly, opt.zmp_margin_m)
        pos, rpy = world.base_pose()
        logs["t"].append(t_s)
        logs["cog_err"].append(float(np.linalg.norm(out.task_err[:3])))
        logs["stance"].append(loop.stance)
        logs["ss"].append(ss)
        logs["zmp"].append(zmp)
        logs["zmp_rel"].append(zmp - pts[loop.stance][:, :2].mean(axis=0))
        logs["zin"].append(zin)
        logs["zin_m"].append(zin_m)
        logs["h"].append(pos[2])
        tilt = _tilt_rad(rpy)
        logs["tilt"].append(tilt)
        logs["fz"].append([float(loads[RIGHT].sum()), float(loads[LEFT].sum())])
        logs["phase"].append(ph)
        logs["steps"].append(sw.steps_done(t_s))
        if not state["fell"] and (pos[2] < opt.fall_height_m or tilt > opt.fall_tilt_rad):
            state["fell"] = True
            state["t_fall"] = t_s
            state["reason"] = (f"trunk height {pos[2]:.3f} m < {opt.fall_height_m} m" if pos[2] < opt.fall_height_m
                               else f"tilt {tilt:.3f} rad > {opt.fall_tilt_rad} rad")
        return list(to_sim_joints(out.qdd_ref_rad_s2)[n] for n in names)

    mini = MiniHost(host_bus, host_joints(rig), rig.host_period_s, rig.bus.mode is BusMode.FD, law,
                    refs_after_feedback=True)
    duration = sw.duration_s if opt.t_max_s is None else min(sw.duration_s, opt.t_max_s)
    mini.inline_cycles = int(round(duration / rig.host_period_s)) + 10
    sim.host_step = mini.inline_cycle
    sim.host_refs_step = mini.inline_refs
    t_wall = time.perf_counter()
    summary: dict[str, Any] = {}
    try:
        n_chunks = int(math.ceil(duration / opt.chunk_s))
        for _ in range(n_chunks):
            summary = sim.run(opt.chunk_s)
            if mini.error is not None or state["fell"]:
                break
    finally:
        mini.stop_event.set()
        sim.close()
        link.close()
        host_bus.shutdown()
        pb.disconnect(client)
    wall = time.perf_counter() - t_wall
    if mini.error is not None:
        raise mini.error
    lg = {k: np.array(v) for k, v in logs.items()}
    t = lg["t"]
    ph = lg["phase"]
    stand_last = (ph == "stand") & (t >= opt.t_stand_s - 1.0)
    walk = ph == "walk"
    if state["fell"]:
        walk = walk & (t < state["t_fall"])
    ss = lg["ss"] & walk
    ce = lg["cog_err"]

    def _mx(a):
        return float(np.max(a)) if a.size else float("nan")

    def _rms(a):
        return float(np.sqrt(np.mean(a * a))) if a.size else float("nan")

    n_ss = int(ss.sum())
    return SimWalkResult(
        fell=state["fell"], fall_time_s=state["t_fall"], fall_reason=state["reason"], t_end_s=float(t[-1]) if t.size else 0.0,
        steps=int(lg["steps"][walk].max()) if walk.any() else 0,
        stand_cog_err_max_m=_mx(ce[stand_last]), stand_cog_err_rms_m=_rms(ce[stand_last]),
        walk_cog_err_max_m=_mx(ce[walk]), walk_cog_err_rms_m=_rms(ce[walk]),
        zmp_inside_fraction=float(lg["zin"][ss].mean()) if n_ss else float("nan"),
        zmp_inside_margin_fraction=float(lg["zin_m"][ss].mean()) if n_ss else float("nan"),
        single_support_samples=n_ss, min_trunk_height_m=float(lg["h"].min()), max_tilt_rad=float(lg["tilt"].max()),
        saturated_cycles=state["sat"], missing_feedback_cycles=mini.missing_feedback, wall_s=wall,
        real_time_factor=(float(t[-1]) / wall if t.size and wall > 0 else 0.0), summary=summary, log=lg)


def _corners_hull(p2: np.ndarray) -> np.ndarray:
    """Counter-clockwise hull of the 4 measured sole corners (x, y world)."""
    return _hull(p2)
