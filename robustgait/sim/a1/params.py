"""Physical parameters of the project's own Unitree A1 model: link inertials, geometry, joint
ranges, motors, contact constants and the payload box.

Every number comes from ``reference/a1_facts.md`` (cited below as *facts §n*); no third-party
model file is copied. The model (:mod:`.mjcf`) is generated from the frozen record
:class:`A1Params`, so a heavier trunk, another foot friction or a payload needs no second file::

    from dataclasses import replace
    model = load_model(replace(A1Params(), foot_friction=0.5), payload=Payload(mass_kg=3.0))
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robustgait.errors import UserError

__all__ = ["A1Params", "LinkInertial", "ModelConfigError", "Payload"]


class ModelConfigError(UserError, ValueError):
    """A model or payload record has a bad field (the message names the field and the fix)."""


@dataclass(frozen=True)
class LinkInertial:
    """Inertial of one body: mass, COM in the body frame, full tensor about the COM.

    ``inertia_kgm2`` is (Ixx, Iyy, Izz, Ixy, Ixz, Iyz) in body axes, MuJoCo's ``fullinertia``
    order. For the legs the record holds the FR leg's values; the other legs are mirrored.
    """

    mass_kg: float
    com_m: tuple[float, float, float]
    inertia_kgm2: tuple[float, float, float, float, float, float]

    def __post_init__(self) -> None:
        if not self.mass_kg > 0:
            raise ModelConfigError(
                f"mass_kg must be > 0 (got {self.mass_kg}); give the link mass in kg"
            )
        ixx, iyy, izz, ixy, ixz, iyz = self.inertia_kgm2
        tensor = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
        eig = np.linalg.eigvalsh(tensor)
        # Triangle inequality of principal moments (a physical body), with round-off slack.
        if eig[0] <= 0 or eig[2] > eig[0] + eig[1] + 1e-12:
            raise ModelConfigError(
                f"inertia_kgm2 {self.inertia_kgm2} is not a physical inertia tensor; give "
                "(Ixx, Iyy, Izz, Ixy, Ixz, Iyz) about the COM in kg m^2"
            )

    def mirrored(self, flip_x: bool, flip_y: bool) -> LinkInertial:
        """The inertial reflected in the body's x = 0 and/or y = 0 plane.

        Reflecting x flips COM x and the products Ixy, Ixz; reflecting y flips COM y and
        Ixy, Iyz (facts §3 lists exactly these sign patterns for the hips and thighs).
        """
        sx = -1.0 if flip_x else 1.0
        sy = -1.0 if flip_y else 1.0
        cx, cy, cz = self.com_m
        ixx, iyy, izz, ixy, ixz, iyz = self.inertia_kgm2
        return LinkInertial(
            self.mass_kg,
            (sx * cx, sy * cy, cz),
            (ixx, iyy, izz, sx * sy * ixy, sx * ixz, sy * iyz),
        )


# Facts §3 (MEN values, full tensors rebuilt from principal moments + quaternions).
_TRUNK = LinkInertial(
    4.713, (0.0, 0.0041, -0.0005), (0.0158533, 0.0377999, 0.0456542, -3.66e-5, -6.11e-5, -2.75e-5)
)
_FR_HIP = LinkInertial(
    0.696,
    (-0.003311, -0.000635, 3.1e-5),
    (0.000469246, 0.00080749, 0.000552929, 9.409e-6, -3.42e-7, 4.66e-7),
)
_RIGHT_THIGH = LinkInertial(
    1.013,
    (-0.003237, 0.022327, -0.027326),
    (0.005529065, 0.005139339, 0.001367788, -4.825e-6, 3.43869e-4, -2.2448e-5),
)
_CALF = LinkInertial(  # calf + foot lumped (facts §3)
    0.226,
    (0.00472659, 0.0, -0.131975),
    (0.003385563, 0.00340344, 4.385089e-5, 0.0, -1.674269e-4, 0.0),
)


@dataclass(frozen=True)
class A1Params:
    """Parameter record of the A1 model (SI units; defaults from facts §2–§9).

    Attributes
    ----------
    trunk, hip, thigh, calf : LinkInertial
        Inertials (facts §3). ``hip`` is the FR hip (mirrored in x and y for the others),
        ``thigh`` the right thigh (mirrored in y for the left legs), ``calf`` is shared and
        includes the foot mass.
    hip_offset_m : (x, y) of the FR/FL/RR/RL hip frames in the trunk, signs per leg (facts §2).
    thigh_offset_y_m : lateral offset of the thigh frame in the hip frame (facts §2).
    thigh_length_m, calf_length_m : link lengths (facts §2).
    foot_radius_m : foot sphere radius (facts §6).
    foot_friction : sliding friction of the foot (facts §6: 0.8); it wins over the floor's.
    hip_range_rad, thigh_range_rad, calf_range_rad : joint ranges (facts §4).
    joint_damping_Nms : viscous joint damping, N m s / rad. 0.01, the value of Unitree's own
        MJCF and URDF (facts §4), not MEN's 1 / 2: those were chosen to damp MEN's kp = 100
        position servos (which have kv = 0). Under torque control the damping comes from the
        whole-body controller's K_D; a large passive damping would be an unmodelled brake
        (2 N m s/rad at a 10 rad/s swing is 20 N m, most of the 33.5 N m budget).
    armature_kgm2, frictionloss_Nm : rotor inertia and dry friction per joint (facts §4).
    torque_limit_Nm : symmetric motor control range (facts §5: 33.5 on all joints).
    calf_capsule_end_m : where the calf capsule's axis ends, measured down the calf from the
        knee. Its lowest point (end + radius = 0.152 m) is 6.8 cm above the foot sphere's lowest
        point along the calf (0.22 m); at the standing pose, calf 0.9 rad from vertical, that is
        0.06 * cos(0.9) + 0.02 - 0.012 = 4.5 cm of height, so 3 cm of foot penetration still
        leaves 1.5 cm of clearance (trap 13 of docs/design.md).
    calf_capsule_radius_m : radius of the calf capsule.
    timestep_s : simulation step (the WBC runs at 1 kHz).
    impratio : friction-to-normal impedance ratio of the elliptic cones (facts §7: 100).
    home_trunk_height_m, home_joint_rad : standing keyframe "home" (facts §8); the feet then
        sit 1.36 mm above the floor.
    self_collision : let robot geoms collide with each other (off: see module docstring).
    """

    trunk: LinkInertial = _TRUNK
    hip: LinkInertial = _FR_HIP
    thigh: LinkInertial = _RIGHT_THIGH
    calf: LinkInertial = _CALF
    hip_offset_m: tuple[float, float] = (0.183, 0.047)
    thigh_offset_y_m: float = 0.08505
    thigh_length_m: float = 0.2
    calf_length_m: float = 0.2
    foot_radius_m: float = 0.02
    foot_friction: float = 0.8
    hip_range_rad: tuple[float, float] = (-0.802851, 0.802851)
    thigh_range_rad: tuple[float, float] = (-1.0472, 4.18879)
    calf_range_rad: tuple[float, float] = (-2.69653, -0.916298)
    joint_damping_Nms: float = 0.01
    armature_kgm2: float = 0.01
    frictionloss_Nm: float = 0.2
    torque_limit_Nm: float = 33.5
    calf_capsule_end_m: float = 0.14
    calf_capsule_radius_m: float = 0.012
    timestep_s: float = 0.001
    impratio: float = 100.0
    home_trunk_height_m: float = 0.27
    home_joint_rad: tuple[float, float, float] = (0.0, 0.9, -1.8)
    self_collision: bool = False

    def __post_init__(self) -> None:
        positive = {
            "thigh_offset_y_m": self.thigh_offset_y_m,
            "thigh_length_m": self.thigh_length_m,
            "calf_length_m": self.calf_length_m,
            "foot_radius_m": self.foot_radius_m,
            "foot_friction": self.foot_friction,
            "torque_limit_Nm": self.torque_limit_Nm,
            "calf_capsule_radius_m": self.calf_capsule_radius_m,
            "timestep_s": self.timestep_s,
            "impratio": self.impratio,
        }
        for name, value in positive.items():
            if not value > 0:
                raise ModelConfigError(f"{name} must be > 0 (got {value}); give a positive value")
        for name, value in {
            "joint_damping_Nms": self.joint_damping_Nms,
            "armature_kgm2": self.armature_kgm2,
            "frictionloss_Nm": self.frictionloss_Nm,
        }.items():
            if not value >= 0:
                raise ModelConfigError(f"{name} must be >= 0 (got {value}); use 0 to disable it")
        lowest_calf = self.calf_capsule_end_m + self.calf_capsule_radius_m
        if not 0 < lowest_calf < self.calf_length_m:
            raise ModelConfigError(
                "calf_capsule_end_m + calf_capsule_radius_m must lie in (0, calf_length_m) "
                f"(got {lowest_calf:.4g} vs {self.calf_length_m}); end the calf capsule above "
                "the foot so the foot carries the load"
            )
        for name, (lo, hi) in {
            "hip_range_rad": self.hip_range_rad,
            "thigh_range_rad": self.thigh_range_rad,
            "calf_range_rad": self.calf_range_rad,
        }.items():
            if not lo < hi:
                raise ModelConfigError(
                    f"{name} must have lower < upper (got {(lo, hi)}); swap them"
                )

    @property
    def total_mass_kg(self) -> float:
        """Robot mass without payload (facts §3: 12.453 kg)."""
        return self.trunk.mass_kg + 4.0 * (
            self.hip.mass_kg + self.thigh.mass_kg + self.calf.mass_kg
        )

    @property
    def home_qpos(self) -> np.ndarray:
        """qpos (19,) of the standing keyframe "home" (facts §8)."""
        return np.concatenate(
            [
                [0.0, 0.0, self.home_trunk_height_m, 1.0, 0.0, 0.0, 0.0],
                np.tile(self.home_joint_rad, 4),
            ]
        )


@dataclass(frozen=True)
class Payload:
    """A box of ``mass_kg`` welded to the trunk (a child body ``payload`` without joint).

    ``half_size_m`` are the box half-sizes, ``pos_m`` its centre in the trunk frame (default:
    resting on the trunk's top face). Its inertia is the solid box's. ``mass_kg = 0`` means no
    payload body at all.
    """

    mass_kg: float = 0.0
    half_size_m: tuple[float, float, float] = (0.10, 0.06, 0.03)
    pos_m: tuple[float, float, float] = (0.0, 0.0, 0.087)

    def __post_init__(self) -> None:
        if not self.mass_kg >= 0:
            raise ModelConfigError(
                f"payload mass_kg must be >= 0 (got {self.mass_kg}); use 0 for no payload"
            )
        if not all(h > 0 for h in self.half_size_m):
            raise ModelConfigError(
                f"payload half_size_m must be positive (got {self.half_size_m}); give box "
                "half-sizes in metres"
            )

    @property
    def diag_inertia_kgm2(self) -> tuple[float, float, float]:
        """Principal moments of the solid box about its centre."""
        a, b, c = (2.0 * h for h in self.half_size_m)
        k = self.mass_kg / 12.0
        return (k * (b * b + c * c), k * (a * a + c * c), k * (a * a + b * b))
