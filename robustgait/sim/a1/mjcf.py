"""MJCF text of the A1 scene, generated from :class:`~robustgait.sim.a1.params.A1Params`.

Conventions (facts §1 of ``reference/a1_facts.md``): bodies ``trunk`` (free joint ``root``) and
legs FR, FL, RR, RL, each ``X_hip -> X_thigh -> X_calf`` with joints ``X_hip_joint``
(ab/adduction, x), ``X_thigh_joint`` (hip pitch, y), ``X_calf_joint`` (knee, y). The foot is a
sphere geom ``X_foot`` on the calf with a site ``X_foot`` at its centre. Actuators are torque
``motor``s in joint order, gear 1. nq = 19, nv = 18, nu = 12.

Collision design (facts §6, §9 quirk; trap 13 of docs/design.md):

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

from robustgait.model.a1_names import JOINT_NAMES, LEGS
from robustgait.sim.a1.params import A1Params, LinkInertial, Payload
from robustgait.sim.terrain import BlockTerrain, blocks_mjcf, generate_blocks

__all__ = ["a1_mjcf"]

# Sign of a leg's lateral (y) and longitudinal (x) offsets: right legs y < 0, front legs x > 0.
_LEG_SIGN_Y = {"FR": -1.0, "FL": 1.0, "RR": -1.0, "RL": 1.0}
_LEG_SIGN_X = {"FR": 1.0, "FL": 1.0, "RR": -1.0, "RL": -1.0}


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
