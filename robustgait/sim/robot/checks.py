"""The checks a quadruped's MJCF must pass before the stack runs it, each one line naming the
fix (:class:`RobotCheckError`).

The pieces here look at single MuJoCo objects: whether an actuator is a torque motor
(:func:`actuator_problem`), its effective torque limit (:func:`torque_limit`), whether two
geoms collide and where a downward ray meets a geom (:func:`ground_below`), how MuJoCo mixes
the friction of two geoms (:func:`mixed_friction`). :mod:`.description` applies them to a
whole robot.
"""

from __future__ import annotations

import mujoco
import numpy as np

from robustgait.errors import UserError

__all__ = [
    "CONVERT_HINT",
    "MAX_TIMESTEP_S",
    "RobotCheckError",
    "actuator_problem",
    "collides",
    "default_floor_friction",
    "ground_below",
    "mixed_friction",
    "torque_limit",
]

CONVERT_HINT = "`robustgait model convert IN.xml OUT.xml` writes such a copy"
"""The command that turns an MJCF into one the checks accept (motors, feet, floor, step)."""

MAX_TIMESTEP_S = 0.001
"""The longest physics step the layered loop runs: the whole-body controller runs once per step,
at 1 kHz (a 2 ms step would run it at 500 Hz and make the 6.25 ms MPC samples jitter)."""

RAY_START_M = 0.1
"""A downward ray for the floor starts this far above a foot's centre, so a foot that already
sinks into the floor at the keyframe still finds it below."""


class RobotCheckError(UserError, ValueError):
    """A quadruped MJCF the stack cannot run as it is (the message names the fix)."""


def _enum(kind: type, value: int) -> str:
    """MJCF spelling of a MuJoCo enum value: mjBIAS_AFFINE -> affine."""
    return kind(int(value)).name.split("_", 1)[1].lower()


def actuator_problem(model: mujoco.MjModel, i: int, unit: bool = True) -> str | None:
    """What makes actuator ``i`` other than a torque motor, or None.

    A torque motor has no activation dynamics, a fixed gain and no bias: its force is
    ``gain * ctrl``. With ``unit`` it must also have gain 1 and gear 1, so that ``ctrl`` is the
    joint torque in N m (what the whole-body controller writes); without, gain and gear only
    scale the torque limit (:func:`torque_limit`), and the canonical scene rebuilds the motor.
    """
    if model.actuator_dyntype[i] != mujoco.mjtDyn.mjDYN_NONE:
        return f"has activation dynamics ({_enum(mujoco.mjtDyn, model.actuator_dyntype[i])})"
    bias = model.actuator_biasprm[i, :3]
    if model.actuator_biastype[i] != mujoco.mjtBias.mjBIAS_NONE and np.any(bias != 0.0):
        kind = "a position servo" if bias[1] != 0.0 else "a velocity servo"
        return (
            f"is {kind} (biastype {_enum(mujoco.mjtBias, model.actuator_biastype[i])}, "
            f"biasprm {bias[0]:g} {bias[1]:g} {bias[2]:g})"
        )
    if model.actuator_gaintype[i] != mujoco.mjtGain.mjGAIN_FIXED:
        return f"has gaintype {_enum(mujoco.mjtGain, model.actuator_gaintype[i])}"
    if unit and model.actuator_gainprm[i, 0] != 1.0:
        return f"has gain {model.actuator_gainprm[i, 0]:g}"
    if unit and (model.actuator_gear[i, 0] != 1.0 or np.any(model.actuator_gear[i, 1:] != 0.0)):
        return f"has gear {model.actuator_gear[i, 0]:g}"
    return None


def _half(lo_hi: np.ndarray) -> float:
    return float(min(-lo_hi[0], lo_hi[1]))


def torque_limit(model: mujoco.MjModel, i: int, joint: int, servo: bool = False) -> float:
    """The largest joint torque (N m) torque motor ``i`` on ``joint`` can apply in both
    directions: gear × min(gain × ctrlrange, forcerange), then the joint's actuator force range,
    each where it is limited; ``inf`` when nothing limits it. For a ``servo`` (whose control
    is an angle or a velocity) only the force ranges count."""
    limit = np.inf
    if model.actuator_ctrllimited[i] and not servo:
        limit = abs(model.actuator_gainprm[i, 0]) * _half(model.actuator_ctrlrange[i])
    if model.actuator_forcelimited[i]:
        limit = min(limit, _half(model.actuator_forcerange[i]))
    limit *= abs(float(model.actuator_gear[i, 0]))
    if model.jnt_actfrclimited[joint]:
        limit = min(limit, _half(model.jnt_actfrcrange[joint]))
    return float(limit)


def collides(model: mujoco.MjModel, g1: int, g2: int) -> bool:
    """Whether MuJoCo's collision filter (contype/conaffinity, or an explicit pair) lets the
    two geoms touch."""
    bits = (model.geom_contype[g1] & model.geom_conaffinity[g2]) or (
        model.geom_contype[g2] & model.geom_conaffinity[g1]
    )
    if bits:
        return True
    pairs = {(int(a), int(b)) for a, b in zip(model.pair_geom1, model.pair_geom2, strict=True)}
    return (g1, g2) in pairs or (g2, g1) in pairs


def _ray(model: mujoco.MjModel, data: mujoco.MjData, g: int, pnt: np.ndarray) -> float:
    down = np.array([0.0, 0.0, -1.0])
    kind = model.geom_type[g]
    if kind == mujoco.mjtGeom.mjGEOM_HFIELD:
        return float(mujoco.mj_rayHfield(model, data, g, pnt, down))
    if kind == mujoco.mjtGeom.mjGEOM_MESH:
        return float(mujoco.mj_rayMesh(model, data, g, pnt, down))
    return float(
        mujoco.mju_rayGeom(
            data.geom_xpos[g], data.geom_xmat[g], model.geom_size[g], pnt, down, kind
        )  # fmt: skip
    )


def ground_below(
    model: mujoco.MjModel, data: mujoco.MjData, foot: int, centre: np.ndarray
) -> tuple[int, float] | None:
    """(geom id, height) of the highest world geom the foot geom collides with below the
    point ``centre`` (a plane, box, height field, mesh, ...), or None when there is none."""
    start = np.asarray(centre, dtype=float) + np.array([0.0, 0.0, RAY_START_M])
    best: tuple[int, float] | None = None
    for g in range(model.ngeom):
        if model.geom_bodyid[g] != 0 or not collides(model, foot, g):
            continue
        dist = _ray(model, data, g, start)
        if dist >= 0 and (best is None or start[2] - dist > best[1]):
            best = (g, float(start[2] - dist))
    return best


def mixed_friction(model: mujoco.MjModel, g1: int, g2: int) -> float:
    """The sliding friction MuJoCo gives a contact of the two geoms: the geom of higher
    ``priority`` sets it, else the larger of the two."""
    p1, p2 = model.geom_priority[g1], model.geom_priority[g2]
    if p1 != p2:
        return float(model.geom_friction[g1 if p1 > p2 else g2, 0])
    return float(max(model.geom_friction[g1, 0], model.geom_friction[g2, 0]))


def default_floor_friction(model: mujoco.MjModel, g: int) -> float:
    """The sliding friction of geom ``g`` on a plane of MuJoCo's defaults (friction 1,
    priority 0), the floor ``add_floor`` adds."""
    return float(model.geom_friction[g, 0] if model.geom_priority[g] > 0
                 else max(model.geom_friction[g, 0], 1.0))  # fmt: skip
