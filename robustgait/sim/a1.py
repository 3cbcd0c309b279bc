"""The project's own MJCF model of the Unitree A1 and its scenes.

Every number comes from ``reference/a1_facts.md`` (cited below as *facts §n*); no third-party
model file is copied. The model is generated from a frozen parameter record, :class:`A1Params`,
so a heavier trunk, another foot friction or a payload needs no second file::

    from dataclasses import replace
    model = load_model(replace(A1Params(), foot_friction=0.5), payload=Payload(mass_kg=3.0))

Conventions (facts §1): bodies ``trunk`` (free joint ``root``) and legs FR, FL, RR, RL, each
``X_hip -> X_thigh -> X_calf`` with joints ``X_hip_joint`` (ab/adduction, x), ``X_thigh_joint``
(hip pitch, y), ``X_calf_joint`` (knee, y). The foot is a sphere geom ``X_foot`` on the calf with
a site ``X_foot`` at its centre. Actuators are torque ``motor``s in joint order, gear 1.
nq = 19, nv = 18, nu = 12.

Collision design (facts §6, §9 quirk; DESIGN trap 13):

* primitives only: a box for the trunk, cylinders for the hip and thigh motors, capsules for the
  thigh and calf links, a sphere of radius 0.02 m for the foot;
* the calf capsule ends well above the foot sphere, so the foot carries the load and the calf
  clears the ground even with 3 cm of foot penetration at the standing pose (checked by a test);
* the foot keeps MuJoCo's default contact softness (no soft ``solimp``), ``condim`` 3 (a point
  contact: what the whole-body controller models) and ``priority`` 1 so its friction wins
  over the floor's;
* robot geoms collide with the world (floor, blocks) only, not with each other, unless
  ``self_collision`` is set: the controllers model no self-contact, and the failure test of the
  validation stage is ground contact of the trunk or a knee-to-toe link.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from robustgait.errors import UserError
from robustgait.model.a1_names import JOINT_NAMES, LEGS, ModelNameError, check_a1_names
from robustgait.sim.terrain import BlockTerrain, blocks_mjcf, generate_blocks

__all__ = [
    "A1Params",
    "JOINT_NAMES",
    "LEGS",
    "LinkInertial",
    "ModelConfigError",
    "Payload",
    "a1_mjcf",
    "foot_forces_world",
    "ground_contacts",
    "load_model",
    "load_scene",
]


# Sign of a leg's lateral (y) and longitudinal (x) offsets: right legs y < 0, front legs x > 0.
_LEG_SIGN_Y = {"FR": -1.0, "FL": 1.0, "RR": -1.0, "RL": 1.0}
_LEG_SIGN_X = {"FR": 1.0, "FL": 1.0, "RR": -1.0, "RL": -1.0}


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
        leaves 1.5 cm of clearance (DESIGN trap 13).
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


def _f(*values: float) -> str:
    """Numbers for the MJCF: 10 significant digits, space separated."""
    return " ".join(f"{float(v):.10g}" for v in values)


def _inertial_xml(link: LinkInertial) -> str:
    return (
        f'<inertial pos="{_f(*link.com_m)}" mass="{_f(link.mass_kg)}" '
        f'fullinertia="{_f(*link.inertia_kgm2)}"/>'
    )


def _leg_xml(p: A1Params, leg: str, indent: str) -> str:
    sx, sy = _LEG_SIGN_X[leg], _LEG_SIGN_Y[leg]
    hip = p.hip.mirrored(flip_x=sx < 0, flip_y=sy > 0)
    thigh = p.thigh.mirrored(flip_x=False, flip_y=sy > 0)
    i0, i1, i2, i3 = (indent + "  " * k for k in range(4))
    hx, hy = p.hip_offset_m
    foot_z = -p.calf_length_m
    return "\n".join(
        [
            f'{i0}<body name="{leg}_hip" pos="{_f(sx * hx, sy * hy, 0)}">',
            f"{i1}{_inertial_xml(hip)}",
            f'{i1}<joint name="{leg}_hip_joint" class="abduction"/>',
            # Abduction motor housing: cylinder along x at the hip axis.
            f'{i1}<geom name="{leg}_hip" type="cylinder" size="0.046 0.02" zaxis="1 0 0"/>',
            f'{i1}<body name="{leg}_thigh" pos="{_f(0, sy * p.thigh_offset_y_m, 0)}">',
            f"{i2}{_inertial_xml(thigh)}",
            f'{i2}<joint name="{leg}_thigh_joint" class="hip"/>',
            # Hip-pitch motor (cylinder along y) and the thigh link.
            f'{i2}<geom name="{leg}_thigh_motor" type="cylinder" size="0.04 0.02" zaxis="0 1 0"/>',
            f'{i2}<geom name="{leg}_thigh" type="capsule" size="0.016" '
            f'fromto="0 0 0 0 0 {_f(-p.thigh_length_m)}"/>',
            f'{i2}<body name="{leg}_calf" pos="{_f(0, 0, -p.thigh_length_m)}">',
            f"{i3}{_inertial_xml(p.calf)}",
            f'{i3}<joint name="{leg}_calf_joint" class="knee"/>',
            f'{i3}<geom name="{leg}_calf" type="capsule" size="{_f(p.calf_capsule_radius_m)}" '
            f'fromto="0 0 0 0 0 {_f(-p.calf_capsule_end_m)}"/>',
            f'{i3}<geom name="{leg}_foot" class="foot" pos="0 0 {_f(foot_z)}"/>',
            f'{i3}<site name="{leg}_foot" pos="0 0 {_f(foot_z)}" size="0.005"/>',
            f"{i2}</body>",
            f"{i1}</body>",
            f"{i0}</body>",
        ]
    )


def _payload_xml(payload: Payload, indent: str) -> str:
    if payload.mass_kg == 0.0:
        return ""
    return (
        f'{indent}<body name="payload" pos="{_f(*payload.pos_m)}">\n'
        f'{indent}  <inertial pos="0 0 0" mass="{_f(payload.mass_kg)}" '
        f'diaginertia="{_f(*payload.diag_inertia_kgm2)}"/>\n'
        f'{indent}  <geom name="payload" type="box" size="{_f(*payload.half_size_m)}" '
        f'rgba="0.8 0.5 0.1 1"/>\n'
        f"{indent}</body>"
    )


def a1_mjcf(
    params: A1Params | None = None,
    *,
    terrain: BlockTerrain | None = None,
    payload: Payload | None = None,
) -> str:
    """MJCF text of a scene: floor (+ optional block terrain) and the A1 (+ optional payload).

    Parameters
    ----------
    params : A1Params, optional
        Robot parameters (default: the facts' A1).
    terrain : BlockTerrain, optional
        Rough terrain of seeded blocks; ``None`` gives the flat-ground scene.
    payload : Payload, optional
        A box fixed to the trunk; ``None`` or ``mass_kg = 0`` gives none.

    Returns
    -------
    str
        A complete MJCF document for :func:`mujoco.MjModel.from_xml_string`.
    """
    p = A1Params() if params is None else params
    robot_affinity = 1 if p.self_collision else 0
    lim = _f(-p.torque_limit_Nm, p.torque_limit_Nm)
    legs = "\n".join(_leg_xml(p, leg, "      ") for leg in LEGS)
    payload_xml = _payload_xml(payload, "      ") if payload is not None else ""
    terrain_xml = blocks_mjcf(generate_blocks(terrain)) if terrain is not None else ""
    motors = "\n".join(
        f'    <motor name="{name.removesuffix("_joint")}" joint="{name}" class="a1"/>'
        for name in JOINT_NAMES
    )
    home = _f(*p.home_qpos)
    hx, hy = p.hip_offset_m
    return f"""<mujoco model="robustgait_a1">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{_f(p.timestep_s)}" cone="elliptic" impratio="{_f(p.impratio)}"/>
  <visual><global offwidth="1280" offheight="720"/></visual>
  <default>
    <default class="a1">
      <joint damping="{_f(p.joint_damping_Nms)}" armature="{_f(p.armature_kgm2)}"
             frictionloss="{_f(p.frictionloss_Nm)}"/>
      <geom contype="1" conaffinity="{robot_affinity}" condim="3" rgba="0.2 0.2 0.22 1"/>
      <site group="4" rgba="1 0 0 1"/>
      <motor gear="1" ctrlrange="{lim}"/>
      <default class="abduction">
        <joint axis="1 0 0" range="{_f(*p.hip_range_rad)}"/>
      </default>
      <default class="hip">
        <joint axis="0 1 0" range="{_f(*p.thigh_range_rad)}"/>
      </default>
      <default class="knee">
        <joint axis="0 1 0" range="{_f(*p.calf_range_rad)}"/>
      </default>
      <default class="foot">
        <geom type="sphere" size="{_f(p.foot_radius_m)}" priority="1" condim="3"
              friction="{_f(p.foot_friction, 0.02, 0.01)}" rgba="0.1 0.1 0.1 1"/>
      </default>
    </default>
  </default>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.75 0.78 0.8" rgb2="0.6 0.63 0.66"
             width="300" height="300"/>
    <material name="grid" texture="grid" texrepeat="8 8" reflectance="0"/>
  </asset>
  <worldbody>
    <light name="sun" pos="0 0 4" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="0 0 0.05" material="grid" contype="0" conaffinity="1"/>
{terrain_xml}
    <body name="trunk" pos="0 0 {_f(p.home_trunk_height_m)}" childclass="a1">
      <freejoint name="root"/>
      {_inertial_xml(p.trunk)}
      <geom name="trunk" type="box" size="0.1335 0.097 0.057"/>
      <site name="imu" pos="0 0 0" size="0.01"/>
{payload_xml}
{legs}
    </body>
  </worldbody>
  <actuator>
{motors}
  </actuator>
  <keyframe>
    <key name="home" qpos="{home}"/>
  </keyframe>
  <!-- hip frames at (+-{_f(hx)}, +-{_f(hy)}, 0) in the trunk; legs {", ".join(LEGS)} -->
</mujoco>
"""


def load_model(
    params: A1Params | None = None,
    *,
    terrain: BlockTerrain | None = None,
    payload: Payload | None = None,
) -> mujoco.MjModel:
    """Compile the scene of :func:`a1_mjcf` with ``mujoco.MjModel.from_xml_string``."""
    return mujoco.MjModel.from_xml_string(a1_mjcf(params, terrain=terrain, payload=payload))


def load_scene(
    model_path: str | Path | None = None,
    *,
    terrain: BlockTerrain | None = None,
    payload: Payload | None = None,
) -> mujoco.MjModel:
    """The scene on our own model (``model_path`` None) or on another A1 description.

    Another MJCF gets the same block terrain (world boxes named ``block_NNNN``, colliding with
    the robot only) and payload (a welded box body ``payload`` on ``trunk``) added with
    ``mujoco.MjSpec``; it must use the names of :mod:`robustgait.model.a1_names`, checked here
    so that a missing one is a one-line :class:`ModelNameError`.
    """
    if model_path is None:
        return load_model(terrain=terrain, payload=payload)
    path = Path(model_path)
    if not path.is_file():
        raise ModelNameError(f"--model {path}: no such MJCF file; pass the path of an A1 .xml")
    try:
        mspec = mujoco.MjSpec.from_file(str(path))
    except ValueError as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else "parse error"
        raise ModelNameError(f"--model {path}: not a loadable MJCF ({first})") from None
    if mspec.body("trunk") is None:
        raise ModelNameError(
            f"{path} has no body named 'trunk'; rename it in the MJCF or use a model with the "
            "A1 names (robustgait.model.a1_names)"
        )
    if terrain is not None:
        blocks = generate_blocks(terrain)
        for i, (c, h) in enumerate(zip(blocks.centre_m, blocks.half_size_m, strict=True)):
            mspec.worldbody.add_geom(
                name=f"block_{i:04d}",
                type=mujoco.mjtGeom.mjGEOM_BOX,
                pos=c.tolist(),
                size=h.tolist(),
                contype=0,
                conaffinity=1,
            )
    if payload is not None and payload.mass_kg > 0:
        body = mspec.body("trunk").add_body(
            name="payload",
            pos=list(payload.pos_m),
            mass=payload.mass_kg,
            inertia=list(payload.diag_inertia_kgm2),
            explicitinertial=True,
        )
        body.add_geom(
            name="payload",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=list(payload.half_size_m),
            contype=0,
            conaffinity=0,
            mass=0.0,
        )
    try:
        model = mspec.compile()
    except ValueError as exc:
        raise ModelNameError(f"--model {path}: does not compile ({exc})") from None
    check_a1_names(model, str(path))
    return model


def _robot_geom_mask(model: mujoco.MjModel) -> np.ndarray:
    """Boolean mask (ngeom,) of geoms on robot bodies (not on the world body)."""
    return model.geom_bodyid != 0


def ground_contacts(model: mujoco.MjModel, data: mujoco.MjData) -> list[str]:
    """Names of robot geoms other than the feet that touch the world (floor or blocks).

    The validation stage's failure test (DESIGN §2): the trunk or a knee-to-toe link touching
    the ground. Read after ``mj_step2`` (or ``mj_forward``) so the contacts are current.
    """
    robot = _robot_geom_mask(model)
    names: set[str] = set()
    for i in range(data.ncon):
        g1, g2 = int(data.contact.geom1[i]), int(data.contact.geom2[i])
        for g, other in ((g1, g2), (g2, g1)):
            if robot[g] and not robot[other]:
                name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or f"geom{g}"
                if not name.endswith("_foot"):
                    names.add(name)
    return sorted(names)


def foot_forces_world(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """Ground-reaction forces on the four feet, (4, 3) in world axes, legs in ``LEGS`` order.

    Sums every contact between a foot geom and a world geom. Read after ``mj_step2`` (DESIGN
    trap 14), when ``efc_force`` belongs to the step just taken.
    """
    foot_ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"{leg}_foot") for leg in LEGS]
    out = np.zeros((4, 3))
    wrench = np.zeros(6)
    for i in range(data.ncon):
        g1, g2 = int(data.contact.geom1[i]), int(data.contact.geom2[i])
        for k, gid in enumerate(foot_ids):
            if gid in (g1, g2):
                mujoco.mj_contactForce(model, data, i, wrench)
                # Contact frame rows: normal (from geom1 to geom2), two tangents; the force acts
                # on geom2 with this sign and on geom1 with the opposite one.
                f_world = data.contact.frame[i].reshape(3, 3).T @ wrench[:3]
                out[k] += f_world if gid == g2 else -f_world
    return out
