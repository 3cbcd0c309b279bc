"""One quadruped described from its MJCF: :func:`describe` (the A1 is one instance of it).

From a compiled model and three choices (the joint name pattern, the standing keyframe or pose)
it derives everything the stack needs to know about a 12-joint quadruped, and refuses with one
line naming the fix what it cannot run (:class:`~.checks.RobotCheckError`):

* the trunk: the body of the one free joint;
* per leg, in the canonical order FR, FL, RR, RL (whatever the kinematic tree's order): the
  three hinge joints ``pattern.format(leg=..., part=hip|thigh|calf)`` with their dofs and qpos
  addresses; the torque motor on each (found through its transmission, in any order) and its
  effective torque limit (:func:`~.checks.torque_limit`); the foot, the lowest sphere geom of
  the knee subtree, and its radius; the shank, the other colliding geoms of that subtree; the
  thigh and calf lengths;
* the standing pose, lowered until the lowest foot touches the ground below it;
* the template numbers of eq. 1 at that pose: mass, composite inertia about the COM in trunk
  axes, COM height, hip (abduction axis) and foot positions relative to the COM;
* the foot-floor friction MuJoCo applies and the timestep.

Checks, in this order: one free joint; 12 hinge joints matching the pattern; one torque motor
per joint; finite torque limits; sphere feet; a floor under every foot; each foot on its own
corner of the COM at stance (FR front-right: this catches swapped labels and flipped joint
axes); a timestep of at most :data:`~.checks.MAX_TIMESTEP_S`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from robustgait.model.a1_names import JOINT_PATTERN, LEGS, PARTS
from robustgait.sim.robot.checks import (
    CONVERT_HINT,
    MAX_TIMESTEP_S,
    RobotCheckError,
    actuator_problem,
    default_floor_friction,
    ground_below,
    mixed_friction,
    torque_limit,
)

__all__ = [
    "DEFAULT_JOINT_PATTERN",
    "LegDescription",
    "RobotDescription",
    "describe",
    "subtree_bodies",
]

DEFAULT_JOINT_PATTERN = JOINT_PATTERN

CORNER_SIGNS = {"FR": (1, -1), "FL": (1, 1), "RR": (-1, -1), "RL": (-1, 1)}
"""Sign of each leg's foot (x, y) relative to the COM at stance, in trunk axes."""


@dataclass(frozen=True)
class LegDescription:
    """One leg, its joints in the order hip (abduction), thigh, calf (knee)."""

    name: str
    joints: tuple[str, str, str]
    joint_ids: tuple[int, int, int]
    dofs: tuple[int, int, int]
    qpos: tuple[int, int, int]
    actuators: tuple[int, int, int]
    torque_limit_Nm: tuple[float, float, float]
    hip_body: int  # the abduction joint's body
    knee_body: int  # the knee joint's body
    foot_geom: int
    foot_body: int
    foot_radius_m: float
    shank_geoms: tuple[int, ...]
    thigh_m: float
    calf_m: float


@dataclass(frozen=True)
class RobotDescription:
    """What :func:`describe` derives (module text). Arrays are in the canonical leg order."""

    source: str
    trunk_body: int
    trunk_name: str
    legs: tuple[LegDescription, ...]
    qpos_stand: np.ndarray = field(repr=False)
    keyframe: str | None
    mass_kg: float
    inertia_kgm2: np.ndarray
    com_height_m: float
    foot_offsets_m: np.ndarray  # (4, 2)
    hip_offsets_m: np.ndarray  # (4, 3)
    gravity_mps2: float
    friction_mu: float
    timestep_s: float
    has_floor: bool = True
    trunk_top_m: float = 0.0  # the top of the trunk's colliding geoms, trunk frame (a payload)

    @property
    def torque_limits_Nm(self) -> np.ndarray:
        """The 12 effective torque limits, legs FR, FL, RR, RL, joints hip, thigh, calf."""
        return np.array([t for leg in self.legs for t in leg.torque_limit_Nm])

    @property
    def reach_m(self) -> float:
        """The longest leg's thigh + calf."""
        return max(leg.thigh_m + leg.calf_m for leg in self.legs)

    @property
    def hip_height_m(self) -> float:
        """The mean hip (abduction axis) height above the ground at stance."""
        return float(self.com_height_m + np.mean(self.hip_offsets_m[:, 2]))

    def robot_table(self, digits: int = 5) -> dict:
        """The spec's ``[robot]`` table of this robot (the template of eq. 1)."""

        def r(a):
            return np.round(np.asarray(a, dtype=float), digits + 1).tolist()

        return {
            "mass_kg": round(self.mass_kg, digits),
            "inertia_kgm2": r(self.inertia_kgm2),
            "com_height_m": round(self.com_height_m, digits),
            "foot_offsets_m": np.round(self.foot_offsets_m, digits).tolist(),
            "gravity_mps2": round(self.gravity_mps2, 4),
            "hip_offsets_m": np.round(self.hip_offsets_m, digits).tolist(),
        }


def _fail(source: str, text: str) -> RobotCheckError:
    return RobotCheckError(f"{source}: {text}")


def _joint(model, source: str, pattern: str, leg: str, part: str) -> int:
    name = pattern.format(leg=leg, part=part)
    jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
    if jid < 0:
        names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) or f"#{j}"
                 for j in range(model.njnt)]  # fmt: skip
        raise _fail(
            source,
            f"the joint pattern '{pattern}' names '{name}', which the model does not have "
            f"(its joints: {', '.join(names[:6])}{', ...' if len(names) > 6 else ''}); set "
            "[model] joint_pattern, e.g. '{leg}_{part}_joint'",
        )
    if model.jnt_type[jid] != mujoco.mjtJoint.mjJNT_HINGE:
        raise _fail(source, f"joint '{name}' is not a hinge; the stack needs 12 hinge joints")
    return jid


def _actuator(model, source: str, jid: int, name: str, servos: bool) -> tuple[int, float]:
    """The one torque motor on joint ``jid`` (or, with ``servos``, a servo with a force
    range, which ``model convert`` replaces by a motor) and its effective torque limit."""
    on = [i for i in range(model.nu)
          if model.actuator_trntype[i] == mujoco.mjtTrn.mjTRN_JOINT
          and model.actuator_trnid[i, 0] == jid]  # fmt: skip
    if len(on) != 1:
        raise _fail(
            source,
            f"joint '{name}' is driven by {len(on)} actuators; the stack needs one torque motor "
            f'per joint: <motor joint="{name}" ctrlrange="-L L"/> ({CONVERT_HINT})',
        )
    i = on[0]
    problem = actuator_problem(model, i, unit=False)
    servo = servos and problem is not None and "servo" in problem
    if problem is not None and not servo:
        act = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, i) or f"#{i}"
        raise _fail(
            source,
            f"actuator '{act}' ({name}) {problem}; the stack needs torque motors: "
            f'<motor joint="{name}" ctrlrange="-L L"/> ({CONVERT_HINT})',
        )
    limit = torque_limit(model, i, jid, servo)
    if not np.isfinite(limit) or limit <= 0:
        what = "servo a forcerange" if servo else "motor a ctrlrange or a forcerange"
        raise _fail(
            source,
            f"joint '{name}' has no finite torque limit; give its {what} (the whole-body "
            "controller plans within it)",
        )
    return i, limit


def subtree_bodies(model: mujoco.MjModel, root: int) -> list[int]:
    """The bodies of the subtree rooted at ``root`` (parents come before children)."""
    out = [root]
    for b in range(root + 1, model.nbody):
        if model.body_parentid[b] in out:
            out.append(b)
    return out


def _colliding(model, g: int) -> bool:
    return bool(model.geom_contype[g] or model.geom_conaffinity[g])


def _feet(model, data, source: str, leg: str, knee_body: int) -> tuple[int, tuple[int, ...]]:
    """The foot (the lowest sphere of the knee subtree at stance) and the shank geoms."""
    bodies = set(subtree_bodies(model, knee_body))
    geoms = [g for g in range(model.ngeom)
             if model.geom_bodyid[g] in bodies and _colliding(model, g)]  # fmt: skip
    spheres = [g for g in geoms if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_SPHERE]
    if not spheres:
        kinds = sorted({mujoco.mjtGeom(int(model.geom_type[g])).name[7:].lower() for g in geoms})
        what = ", ".join(kinds) or "nothing"
        raise _fail(
            source,
            f"leg {leg} has no sphere foot (its knee subtree collides with {what}); the stack "
            "needs sphere feet: give the foot a sphere geom",
        )
    foot = min(spheres, key=lambda g: float(data.geom_xpos[g, 2] - model.geom_size[g, 0]))
    return foot, tuple(g for g in geoms if g != foot)


def _stand(model, source: str, keyframe: str | None, pose_rad) -> tuple[np.ndarray, str | None]:
    """qpos of the standing keyframe, or the model's qpos0 with ``pose_rad`` on the legs."""
    if pose_rad is None:
        name = keyframe or "home"
        key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, name)
        if key < 0:
            raise _fail(
                source,
                f"has no keyframe '{name}'; name the standing keyframe ([model] keyframe) or "
                "give the standing joint angles ([model] standing_pose_rad)",
            )
        return np.array(model.key_qpos[key], dtype=float), name
    return np.array(model.qpos0, dtype=float), None


def _leg_pose(pose_rad, i: int) -> np.ndarray:
    pose = np.asarray(pose_rad, dtype=float).ravel()
    return pose if pose.size == 3 else pose[3 * i : 3 * i + 3]


def describe(
    model: mujoco.MjModel,
    source: str = "the model",
    *,
    joint_pattern: str = DEFAULT_JOINT_PATTERN,
    keyframe: str | None = None,
    standing_pose_rad=None,
    max_timestep_s: float | None = MAX_TIMESTEP_S,
    require_floor: bool = True,
    servos: bool = False,
) -> RobotDescription:
    """The description of the quadruped ``model`` (module text).

    ``keyframe`` names the standing keyframe (default ``home``); ``standing_pose_rad`` gives
    the standing joint angles instead (hip, thigh, calf: 3 for every leg, or 12, legs FR, FL,
    RR, RL). ``max_timestep_s`` None skips the timestep check, ``require_floor`` False the
    floor check (a missing floor is taken as z = 0; ``model convert`` adds one and sets the
    step; :attr:`RobotDescription.has_floor` says which); ``servos`` accepts position and
    velocity servos with a force range (``model convert`` replaces them by motors).
    """
    free = [j for j in range(model.njnt) if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE]
    if len(free) != 1:
        raise _fail(source, f"has {len(free)} free joints; the stack needs one floating base")
    trunk = int(model.jnt_bodyid[free[0]])
    if model.nv != 18:
        raise _fail(
            source,
            f"has {model.nv - 6} joint dofs besides the floating base; the stack needs exactly "
            "12 hinge joints (3 per leg)",
        )
    qpos, key = _stand(model, source, keyframe, standing_pose_rad)
    found = []
    for i, leg in enumerate(LEGS):
        jids = tuple(_joint(model, source, joint_pattern, leg, p) for p in PARTS)
        if standing_pose_rad is not None:
            qpos[[model.jnt_qposadr[j] for j in jids]] = _leg_pose(standing_pose_rad, i)
        found.append(jids)
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    mujoco.mj_forward(model, data)
    legs, lows, grounds = [], [], []
    for leg, jids in zip(LEGS, found, strict=True):
        names = tuple(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in jids)
        acts = [_actuator(model, source, j, n, servos) for j, n in zip(jids, names, strict=True)]
        knee = int(model.jnt_bodyid[jids[2]])
        foot, shank = _feet(model, data, source, leg, knee)
        r = float(model.geom_size[foot, 0])
        ground = ground_below(model, data, foot, data.geom_xpos[foot])
        if ground is None and not require_floor:
            ground = (-1, 0.0)
        elif ground is None:
            raise _fail(
                source,
                f"no ground under the {leg} foot (no world geom below it that the foot "
                'collides with); add a floor to <worldbody>, e.g. <geom name="floor" '
                'type="plane" size="0 0 0.05"/>, or set [model] add_floor = true',
            )
        grounds.append(ground)
        lows.append(float(data.geom_xpos[foot, 2]) - r - ground[1])
        anchors = data.xanchor[list(jids)]
        legs.append(
            LegDescription(
                name=leg, joints=names, joint_ids=jids,
                dofs=tuple(int(model.jnt_dofadr[j]) for j in jids),
                qpos=tuple(int(model.jnt_qposadr[j]) for j in jids),
                actuators=tuple(a for a, _ in acts),
                torque_limit_Nm=tuple(t for _, t in acts),
                hip_body=int(model.jnt_bodyid[jids[0]]), knee_body=knee, foot_geom=foot,
                foot_body=int(model.geom_bodyid[foot]), foot_radius_m=r, shank_geoms=shank,
                thigh_m=float(np.linalg.norm(anchors[2] - anchors[1])),
                calf_m=float(np.linalg.norm(data.geom_xpos[foot] - anchors[2])),
            )
        )  # fmt: skip
    # lower (or raise) the robot until its lowest foot touches the ground below it
    qpos[2] -= min(lows)
    data.qpos[:] = qpos
    mujoco.mj_forward(model, data)
    return _template(model, data, source, trunk, tuple(legs), qpos, key, grounds, max_timestep_s)


def _trunk_top(model: mujoco.MjModel, trunk: int) -> float:
    """The highest point of the trunk body's colliding geoms in its frame (bounding boxes)."""
    top = 0.0
    for g in range(model.ngeom):
        if model.geom_bodyid[g] != trunk or not _colliding(model, g):
            continue
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, model.geom_quat[g])
        centre, half = model.geom_aabb[g, :3], model.geom_aabb[g, 3:]
        z = model.geom_pos[g, 2] + R.reshape(3, 3)[2] @ centre
        top = max(top, float(z + np.abs(R.reshape(3, 3)[2]) @ half))
    return top


def _template(model, data, source, trunk, legs, qpos, key, grounds, max_timestep_s):
    """The template numbers at the lowered stance, and the checks that need them."""
    com = np.array(data.subtree_com[trunk])
    R = data.xmat[trunk].reshape(3, 3)
    inertia = np.zeros((3, 3))
    for b in subtree_bodies(model, trunk):
        Rb = data.ximat[b].reshape(3, 3)
        d = data.xipos[b] - com
        m = float(model.body_mass[b])
        inertia += Rb @ np.diag(model.body_inertia[b]) @ Rb.T
        inertia += m * (float(d @ d) * np.eye(3) - np.outer(d, d))
    inertia = R.T @ inertia @ R
    feet = np.array([(data.geom_xpos[leg.foot_geom] - com) @ R for leg in legs])
    hips = np.array([(data.xanchor[leg.joint_ids[0]] - com) @ R for leg in legs])
    for leg, (x, y) in zip(legs, feet[:, :2], strict=True):
        sx, sy = CORNER_SIGNS[leg.name]
        if x * sx <= 0 or y * sy <= 0:
            raise _fail(
                source,
                f"leg {leg.name}'s foot stands at (x, y) = ({x:.3f}, {y:.3f}) m from the COM at "
                "stance, not on its own corner; the leg labels are swapped or a joint axis is "
                "flipped: fix the joint names or the standing pose ([model] standing_pose_rad)",
            )
    h = float(model.opt.timestep)
    if max_timestep_s is not None and h > max_timestep_s + 1e-12:
        raise _fail(
            source,
            f"has a {h * 1e3:g} ms physics step; the stack runs the whole-body controller once "
            f"per step at 1 kHz: set [model] timestep_s = {max_timestep_s:g} ({CONVERT_HINT})",
        )
    ground_z = max(z for _, z in grounds)
    has_floor = all(g >= 0 for g, _ in grounds)
    mu = min(
        mixed_friction(model, leg.foot_geom, g) if g >= 0
        else default_floor_friction(model, leg.foot_geom)
        for leg, (g, _) in zip(legs, grounds, strict=True)
    )  # fmt: skip
    return RobotDescription(
        source=source, trunk_body=trunk,
        trunk_name=mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, trunk) or "",
        legs=legs, qpos_stand=qpos, keyframe=key,
        mass_kg=float(model.body_subtreemass[trunk]), inertia_kgm2=inertia,
        com_height_m=float(com[2] - ground_z), foot_offsets_m=feet[:, :2], hip_offsets_m=hips,
        gravity_mps2=float(np.linalg.norm(model.opt.gravity)), friction_mu=mu, timestep_s=h,
        has_floor=has_floor, trunk_top_m=_trunk_top(model, trunk),
    )  # fmt: skip
