"""Turn another A1 description (MuJoCo Menagerie's, say) into one ``--model`` accepts.

:func:`convert_mjcf` reads an MJCF with the A1's body and joint names
(:mod:`robustgait.model.a1_names`) and writes a copy that passes :func:`check_scene`:

* every actuator on an A1 joint becomes a unit-gain torque ``motor`` (no bias, no activation
  dynamics, gear 1), in joint order; its torque limit is the old ``forcerange`` when one was
  set, the old ``ctrlrange`` of a unit-gain motor, else :data:`TORQUE_LIMIT_NM`;
* a leg without a geom ``X_foot`` gets its lowest sphere on ``X_calf`` named so, and a site
  ``X_foot`` at that sphere's centre when it has none;
* a scene without ground under the feet gets a plane ``floor`` at z = 0.

Mesh and texture folders are made absolute, so the copy may live in another folder. Anything
it cannot fix (a missing body, joint or ``home`` keyframe, a leg without a sphere) is one
line that names it.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from robustgait.files import write_text_atomic
from robustgait.model.a1_names import JOINT_NAMES, LEGS, ModelNameError
from robustgait.sim.a1.checks import ModelCheckError, check_floor
from robustgait.sim.a1.scene import _one_line, check_scene, read_mjcf

__all__ = ["TORQUE_LIMIT_NM", "convert_mjcf"]

TORQUE_LIMIT_NM = 33.5
"""The A1's motor torque limit (facts §5), for servos that state no force range."""


def _torque_limit(act) -> float:
    """The torque limit an old actuator implies (module text)."""
    force = np.asarray(act.forcerange, dtype=float)
    if force[1] > force[0] and np.all(np.isfinite(force)):
        return float(min(-force[0], force[1]))
    is_motor = (
        act.gaintype == mujoco.mjtGain.mjGAIN_FIXED
        and act.gainprm[0] == 1.0
        and act.biastype == mujoco.mjtBias.mjBIAS_NONE
    )
    ctrl = np.asarray(act.ctrlrange, dtype=float)
    if is_motor and ctrl[1] > ctrl[0]:
        return float(min(-ctrl[0], ctrl[1]))
    return TORQUE_LIMIT_NM


def _motors(mspec: mujoco.MjSpec) -> list[str]:
    """Replace the actuators of the A1 joints by torque motors in joint order."""
    on_joint = {a.target: a for a in mspec.actuators if a.trntype == mujoco.mjtTrn.mjTRN_JOINT}
    missing = [j for j in JOINT_NAMES if j not in on_joint]
    if missing:
        raise ModelNameError(
            f"no actuator drives joint '{missing[0]}'; add one per joint of "
            "robustgait.model.a1_names.JOINT_NAMES"
        )
    changed = [
        a.name or a.target
        for a in (on_joint[j] for j in JOINT_NAMES)
        if not (a.gaintype == mujoco.mjtGain.mjGAIN_FIXED and a.gainprm[0] == 1.0
                and a.biastype == mujoco.mjtBias.mjBIAS_NONE
                and a.dyntype == mujoco.mjtDyn.mjDYN_NONE and a.gear[0] == 1.0)
    ]  # fmt: skip
    old = [(j, on_joint[j].name, _torque_limit(on_joint[j])) for j in JOINT_NAMES]
    for a in list(mspec.actuators):
        mspec.delete(a)
    for joint, name, lim in old:
        gain = np.zeros(10)
        gain[0] = 1.0
        mspec.add_actuator(
            name=name or joint.removesuffix("_joint"),
            target=joint,
            trntype=mujoco.mjtTrn.mjTRN_JOINT,
            dyntype=mujoco.mjtDyn.mjDYN_NONE,
            gaintype=mujoco.mjtGain.mjGAIN_FIXED,
            gainprm=gain,
            biastype=mujoco.mjtBias.mjBIAS_NONE,
            biasprm=np.zeros(10),
            gear=[1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            ctrllimited=mujoco.mjtLimited.mjLIMITED_TRUE,
            ctrlrange=[-lim, lim],
        )
    return [f"{len(changed)} actuators turned into torque motors"] if changed else []


def _feet(mspec: mujoco.MjSpec) -> list[str]:
    """Name each leg's foot sphere and give it a site (module text)."""
    done: list[str] = []
    for leg in LEGS:
        name = f"{leg}_foot"
        foot = mspec.geom(name)
        calf = mspec.body(f"{leg}_calf")
        if calf is None:
            raise ModelNameError(f"no body named '{leg}_calf'; rename it in the MJCF")
        if foot is None:
            spheres = [g for g in calf.geoms if g.type == mujoco.mjtGeom.mjGEOM_SPHERE]
            if not spheres:
                raise ModelNameError(
                    f"body '{leg}_calf' has no sphere geom to name '{name}'; add the foot sphere"
                )
            foot = min(spheres, key=lambda g: float(g.pos[2]))
            done.append(f"geom {foot.name or '(unnamed)'} named {name}")
            foot.name = name
        if mspec.site(name) is None:
            parent = foot.parent
            parent.add_site(name=name, pos=list(foot.pos), size=[0.005, 0.005, 0.005])
            done.append(f"site {name} added")
    return done


def convert_mjcf(src: str | Path, dst: str | Path) -> list[str]:
    """Write a copy of the MJCF ``src`` at ``dst`` that ``--model`` accepts (module text).

    Returns one line per change made; raises :class:`ModelNameError` or
    :class:`ModelCheckError` (one line) for what it cannot fix.
    """
    src, dst = Path(src), Path(dst)
    mspec = read_mjcf(src, str(src))
    for attr in ("meshdir", "texturedir"):
        folder = getattr(mspec, attr) or ""
        setattr(mspec, attr, str((src.parent / folder).resolve()))
    if mspec.body("trunk") is None:
        raise ModelNameError(f"{src} has no body named 'trunk'; rename the robot's base body")
    changes = _motors(mspec) + _feet(mspec)
    try:
        model = mspec.compile()
        check_floor(model, str(src))
    except ModelCheckError:
        name = "floor" if mspec.geom("floor") is None else "robustgait_floor"
        mspec.worldbody.add_geom(
            name=name, type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0.0, 0.0, 0.05],
            contype=1, conaffinity=1,
        )  # fmt: skip
        changes.append(f"plane '{name}' added under the feet")
    except ValueError as exc:
        raise ModelNameError(
            f"{src}: does not compile ({_one_line(exc, 'compile error')})"
        ) from None
    model = mspec.compile()
    check_scene(model, str(dst))
    write_text_atomic(dst, mspec.to_xml())
    return changes
