"""What an A1 scene must hold beyond the names of :mod:`robustgait.model.a1_names`.

A model that has the right names can still be a different machine: its actuators may be
position servos (MuJoCo Menagerie ships them so), whose "control" is a joint angle and whose
force carries a ``-kp q - kv qdot`` bias, or the scene may have no floor under the feet. Both
run without an error and make every controller "fail" within a fraction of a second, which
reads as a controller result. These checks refuse such a scene with one line that says how
to fix it:

* :func:`check_torque_motors`: actuator i is a torque motor on joint ``JOINT_NAMES[i]``:
  no activation dynamics, ``gaintype fixed`` with gain 1, no bias, gear 1 (the whole-body
  controller writes ``ctrl = tau`` in N m);
* :func:`check_floor`: below every foot of the standing keyframe lies a world geom the foot
  collides with (a plane, a box, a height field, a mesh, ...).
"""

from __future__ import annotations

import mujoco
import numpy as np

from robustgait.errors import UserError
from robustgait.model.a1_names import JOINT_NAMES, LEGS

__all__ = ["CONVERT_HINT", "ModelCheckError", "check_floor", "check_torque_motors"]

CONVERT_HINT = "`robustgait model convert IN.xml OUT.xml` writes such a copy"
"""The command that turns an MJCF with the A1 names into one these checks accept."""

FLOOR_RAY_START_M = 0.1
"""The downward ray for :func:`check_floor` starts this far above a foot's centre, so a foot
that already sinks into the floor at the keyframe still finds it below."""


class ModelCheckError(UserError, ValueError):
    """An A1 scene whose actuators are not torque motors or which has no floor under the feet."""


def _enum(kind: type, value: int) -> str:
    """MJCF spelling of a MuJoCo enum value: mjBIAS_AFFINE -> affine."""
    return kind(int(value)).name.split("_", 1)[1].lower()


def _actuator_problem(model: mujoco.MjModel, i: int) -> str | None:
    """What makes actuator ``i`` other than a unit-gain torque motor, or None."""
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
    if model.actuator_gainprm[i, 0] != 1.0:
        return f"has gain {model.actuator_gainprm[i, 0]:g}"
    if model.actuator_gear[i, 0] != 1.0 or np.any(model.actuator_gear[i, 1:] != 0.0):
        return f"has gear {model.actuator_gear[i, 0]:g}"
    return None


def check_torque_motors(model: mujoco.MjModel, source: str = "the A1 model") -> None:
    """Raise :class:`ModelCheckError` naming the first actuator that is not a torque motor
    (module text); run after :func:`robustgait.model.a1_names.check_a1_names`."""
    for i, joint in enumerate(JOINT_NAMES):
        problem = _actuator_problem(model, i)
        if problem is not None:
            name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, i) or f"#{i}"
            raise ModelCheckError(
                f"{source}: actuator '{name}' ({joint}) {problem}; the A1 stack needs torque "
                f'motors: <motor joint="{joint}" gear="1" ctrlrange="-33.5 33.5"/> '
                f"({CONVERT_HINT})"
            )


def _collides(model: mujoco.MjModel, g1: int, g2: int) -> bool:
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
        mujoco.mju_rayGeom(data.geom_xpos[g], data.geom_xmat[g], model.geom_size[g], pnt, down,
                           kind)  # fmt: skip
    )


def check_floor(model: mujoco.MjModel, source: str = "the A1 model") -> None:
    """Raise :class:`ModelCheckError` when a foot of the keyframe ``home`` has no world geom
    below it that it collides with (module text)."""
    data = mujoco.MjData(model)
    key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "home")
    mujoco.mj_resetDataKeyframe(model, data, max(key, 0))
    mujoco.mj_forward(model, data)
    world = [g for g in range(model.ngeom) if model.geom_bodyid[g] == 0]
    for leg in LEGS:
        foot = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"{leg}_foot")
        site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, f"{leg}_foot")
        start = data.site_xpos[site] + np.array([0.0, 0.0, FLOOR_RAY_START_M])
        if not any(_collides(model, foot, g) and _ray(model, data, g, start) >= 0 for g in world):
            raise ModelCheckError(
                f"{source}: no ground under {leg}_foot (no world geom below it that the foot "
                'collides with); add a floor to <worldbody>, e.g. <geom name="floor" '
                f'type="plane" size="0 0 0.05"/> ({CONVERT_HINT})'
            )
