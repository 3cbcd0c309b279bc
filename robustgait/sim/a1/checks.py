"""What an A1 scene must hold beyond the names of :mod:`robustgait.model.a1_names`.

A model that has the right names can still be a different machine: its actuators may be
position servos (MuJoCo Menagerie ships them so), whose "control" is a joint angle and whose
force carries a ``-kp q - kv qdot`` bias, or the scene may have no floor under the feet. Both
run without an error and make every controller "fail" within a fraction of a second, which
reads as a controller result. These checks refuse such a scene with one line that says how
to fix it:

* :func:`check_torque_motors`: every actuator is a torque motor:
  no activation dynamics, ``gaintype fixed`` with gain 1, no bias, gear 1 (the whole-body
  controller writes ``ctrl = tau`` in N m);
* :func:`check_floor`: below every foot of the standing keyframe lies a world geom the foot
  collides with (a plane, a box, a height field, a mesh, ...).
"""

from __future__ import annotations

import mujoco

from robustgait.model.a1_names import LEGS
from robustgait.sim.robot.checks import (
    CONVERT_HINT,
    RobotCheckError,
    actuator_problem,
    ground_below,
)

__all__ = ["CONVERT_HINT", "ModelCheckError", "check_floor", "check_torque_motors"]



class ModelCheckError(RobotCheckError):
    """An A1 scene whose actuators are not torque motors or which has no floor under the feet."""


def check_torque_motors(model: mujoco.MjModel, source: str = "the A1 model") -> None:
    """Raise :class:`ModelCheckError` naming the first actuator that is not a torque motor
    (module text); run after :func:`robustgait.model.a1_names.check_a1_names`."""
    for i in range(model.nu):
        joint = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, model.actuator_trnid[i, 0])
        problem = actuator_problem(model, i)
        if problem is not None:
            name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, i) or f"#{i}"
            raise ModelCheckError(
                f"{source}: actuator '{name}' ({joint}) {problem}; the A1 stack needs torque "
                f'motors: <motor joint="{joint}" gear="1" ctrlrange="-33.5 33.5"/> '
                f"({CONVERT_HINT})"
            )


def check_floor(model: mujoco.MjModel, source: str = "the A1 model") -> None:
    """Raise :class:`ModelCheckError` when a foot of the keyframe ``home`` has no world geom
    below it that it collides with (module text)."""
    data = mujoco.MjData(model)
    key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "home")
    mujoco.mj_resetDataKeyframe(model, data, max(key, 0))
    mujoco.mj_forward(model, data)
    for leg in LEGS:
        foot = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"{leg}_foot")
        site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, f"{leg}_foot")
        if ground_below(model, data, foot, data.site_xpos[site]) is None:
            raise ModelCheckError(
                f"{source}: no ground under {leg}_foot (no world geom below it that the foot "
                'collides with); add a floor to <worldbody>, e.g. <geom name="floor" '
                f'type="plane" size="0 0 0.05"/> ({CONVERT_HINT})'
            )
