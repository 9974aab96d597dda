"""Parameters of the thesis's robots, straight from its tables (chapter 2).

Table 2.1 (3-D biped, mechanical), Table 2.2 (robot, motors, gears), Table 2.3
(obstacle and modeled cuboid), Table 2.4/2.5/2.6 (2-D biped link, control and
walking parameters).  Values the tables do not give are marked ASSUMED with the
reason; they are the only numbers here not taken from the thesis.

Reading of Table 2.1 vs Table 2.2: the link masses of Table 2.1 add up to
15.0 + 2 x (2.6 + 3.5 + 3.4 + 2.6 + 2.0) = 43.2 kg while Table 2.2 gives the
entire weight as 38.4 kg.  The whole-body model uses Table 2.1 (it needs the
distribution); the LIPM energy and impulse computations take the total mass as
an argument and the tests use Table 2.2's 38.4 kg, as the shove of Fig. 2-15
was given on that robot.
"""

from __future__ import annotations

from dataclasses import dataclass

#: Gravity acceleration [m/s^2] (the thesis writes g without a value).
G_M_S2: float = 9.81


@dataclass(frozen=True)
class LinkParam:
    """One row of Table 2.1: mass [kg], length [m], COG from the upper joint [m]
    (positive along the link, i.e. downward for leg links, upward for the trunk)."""

    mass_kg: float
    length_m: float
    cog_from_upper_m: float


@dataclass(frozen=True)
class Biped3DParams:
    """The 10-DOF biped of Tables 2.1 and 2.2 (6 DOF sagittal, 4 frontal, no yaw)."""

    trunk: LinkParam = LinkParam(15.0, 0.40, 0.200)
    waist: LinkParam = LinkParam(2.6, 0.00, -0.020)
    thigh: LinkParam = LinkParam(3.5, 0.30, 0.126)
    shank: LinkParam = LinkParam(3.4, 0.30, 0.095)
    ankle: LinkParam = LinkParam(2.6, 0.00, -0.020)
    foot: LinkParam = LinkParam(2.0, 0.12, 0.023)
    #: ASSUMED: lateral distance between the two hip joints [m]; not in the tables
    #: (Fig. 2-2 shows the legs a hand's width apart).  Same as hil_sim/rigs/biped3d.urdf.
    hip_width_m: float = 0.18
    #: ASSUMED: sole size (travel direction x lateral) [m], sole centre under the ankle, as the
    #: simulator rig's foot box.  The thesis gives the foot link's 0.12 m as its length from
    #: the ankle joint to the sole.
    sole_length_m: float = 0.24
    sole_width_m: float = 0.14
    #: Table 2.2: entire weight [kg] (see the module note on the 43.2 kg sum).
    total_mass_table22_kg: float = 38.4
    #: Table 2.2: joint-side torque limits [N m] = motor torque x 100:1 gear.
    #: Continuous 0.201 N m x 100 = 20.1 N m; stall 2.5 N m x 100 = 250 N m capped by the
    #: gear's maximum acceptable torque of 110 N m.
    tau_continuous_Nm: float = 20.1
    tau_peak_Nm: float = 110.0
    #: Table 2.2: motor rotor 134 g cm^2 + gear 0.079e-4 kg m^2, reflected through 100:1 -> 0.213 kg m^2
    motor_inertia_kgm2: float = 134e-7
    gear_inertia_kgm2: float = 0.079e-4
    gear_ratio: float = 100.0

    @property
    def reflected_inertia_kgm2(self) -> float:
        """Joint-side inertia of one motor and gear [kg m^2] (added to the mass-point H)."""
        return (self.motor_inertia_kgm2 + self.gear_inertia_kgm2) * self.gear_ratio ** 2

    @property
    def total_mass_kg(self) -> float:
        """Sum of Table 2.1's link masses (two legs) [kg]."""
        leg = self.waist.mass_kg + self.thigh.mass_kg + self.shank.mass_kg + self.ankle.mass_kg + self.foot.mass_kg
        return self.trunk.mass_kg + 2.0 * leg


@dataclass(frozen=True)
class SpannerObstacle:
    """Table 2.3: the spanner wrench and its modeled cuboid, 0.85 m ahead, announced at 8.0 s."""

    obstacle_max_width_m: float = 0.04
    obstacle_length_m: float = 0.18
    obstacle_height_m: float = 0.006
    cuboid_depth_m: float = 0.07  # along the travel direction y
    cuboid_width_m: float = 0.17  # along the lateral direction x
    cuboid_height_m: float = 0.006
    distance_ahead_m: float = 0.85  # section 2.5.4
    announced_at_s: float = 8.0
    #: Section 2.5.4, 2-D experiment: single and double support periods 1.0 s, swing height 0.08 m.
    t_single_s: float = 1.0
    t_double_s: float = 1.0
    swing_height_m: float = 0.08


@dataclass(frozen=True)
class Biped2DParams:
    """Tables 2.4, 2.5, 2.6: the 2-D 6-DOF biped of section 2.6."""

    # Table 2.4 (mass [kg], length [m])
    trunk_mass_kg: float = 1.2
    trunk_length_m: float = 0.25
    thigh_mass_kg: float = 3.6
    thigh_length_m: float = 0.16
    knee_mass_kg: float = 3.6
    knee_length_m: float = 0.16
    ankle_mass_kg: float = 6.8
    ankle_length_m: float = 0.295
    toe_m: float = 0.185  # ankle to toe contact point
    heel_m: float = 0.115  # ankle to heel contact point
    # Table 2.5
    kp_1_s2: float = 900.0
    kv_1_s: float = 60.0
    dob_cutoff_rad_s: float = 100.0
    sampling_period_s: float = 0.001
    # Table 2.6
    t_single_s: float = 3.6
    t_double_s: float = 2.4
    walk_length_m: float = 0.20
    waist_height_m: float = 0.50
    swing_height_m: float = 0.15
    swing_angle: float = 0.15  # "Desired Swing Leg Angle [m]" as printed (unit as in the table)

    @property
    def foot_length_m(self) -> float:
        """Heel-to-toe distance between the two force sensors [m]."""
        return self.toe_m + self.heel_m


@dataclass(frozen=True)
class Table27:
    """Table 2.7: environmental modes extracted per step on the 10 degree slope."""

    heaving_m: tuple[float, ...] = (0.0, 0.00009, 0.00302, 0.00479, 0.01134, 0.01736, 0.02042)
    pitching_rad: tuple[float, ...] = (0.0, 0.00208, 0.01008, 0.11818, 0.15783, 0.19656, 0.17747)
