"""The robot a spec's full-order trials run: its MJCF (``[model]``, or ``--model``), its
description (:func:`robustgait.sim.robot.description.describe`), and the check of the spec's
``[robot]`` template against it (:func:`check_robot`).
"""

from __future__ import annotations

import hashlib

import numpy as np

from robustgait.errors import UserError
from robustgait.sim.a1 import load_model
from robustgait.sim.robot.canonical import RobotSource, canonical_spec
from robustgait.sim.robot.description import RobotDescription, describe
from robustgait.spec import GaitSpec

__all__ = [
    "ROBOT_TOLERANCES",
    "RobotMismatchError",
    "check_robot",
    "model_provenance",
    "robot_source",
    "spec_robot",
]

ROBOT_TOLERANCES = {
    "mass_kg": ("rel", 1e-3),
    "inertia_kgm2 diagonal": ("rel", 1e-2),
    "inertia_kgm2 off-diagonal": ("abs", 1e-4),
    "com_height_m": ("abs", 2.5e-3),
    "foot_offsets_m": ("abs", 1e-3),
    "hip_offsets_m": ("abs", 1e-3),
    "gravity_mps2": ("rel", 1e-3),
}
"""How far ``[robot]`` may lie from the model's description. The COM height's 2.5 mm lets a
keyframe whose feet hover (the A1's, 1.4 mm) stand for the pose lowered onto the floor; the
off-diagonal inertia is absolute (its entries are near zero)."""


class RobotMismatchError(UserError, ValueError):
    """The spec's ``[robot]`` numbers are not those of the model it runs."""


def robot_source(spec: GaitSpec, model_path: str | None = None) -> RobotSource | None:
    """The MJCF of ``spec``'s trials: ``model_path`` (``--model``, with ``[model]``'s reading
    options), else ``[model]``; None for the built-in A1."""
    m = spec.model
    if model_path is None and m.builtin:
        return None
    pose = None if m.standing_pose_rad is None else tuple(m.standing_pose_rad)
    file, package = (m.file, m.package) if model_path is None else (str(model_path), None)
    return RobotSource(
        file=file, package=package, joint_pattern=m.joint_pattern, keyframe=m.keyframe,
        standing_pose_rad=pose, timestep_s=m.timestep_s, add_floor=m.add_floor,
    )  # fmt: skip


BUILTIN = "built-in (robustgait.sim.a1.a1_mjcf)"  # the model_path of our own A1


def model_provenance(spec: GaitSpec, plant: str, model_path: str | None) -> dict[str, str]:
    """``model_path`` and ``model_sha256`` of a full-order validation: the MJCF file
    (``--model``, else the spec's ``[model]``) and its sha256, or our own model and the sha256
    of its generated MJCF (``a1_mjcf()``, the robot without terrain or payload); nothing for
    the template plant."""
    if plant != "a1":
        return {}
    source = robot_source(spec, model_path)
    if source is not None:
        from robustgait.artifacts import file_sha256
        from robustgait.sim.robot.canonical import mjcf_path

        path = mjcf_path(source)
        return {"model_path": str(path.resolve()), "model_sha256": file_sha256(path)}
    from robustgait.sim.a1 import a1_mjcf

    digest = hashlib.sha256(a1_mjcf().encode()).hexdigest()
    return {"model_path": BUILTIN, "model_sha256": digest}


def spec_robot(spec: GaitSpec, model_path: str | None = None) -> RobotDescription:
    """The description of the robot ``spec`` runs, checked against its ``[robot]``."""
    source = robot_source(spec, model_path)
    if source is None:
        desc = describe(load_model(), "the built-in A1")
    else:
        desc = canonical_spec(source)[1]
    check_robot(spec, desc, "--model" if model_path is not None else "[model]")
    return desc


def _close(kind: str, tol: float, a, b) -> bool:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    bound = tol * np.abs(b) if kind == "rel" else tol
    return bool(np.all(np.abs(a - b) <= bound))


def _show(v) -> str:
    a = np.round(np.asarray(v, dtype=float), 5)
    return f"{float(a):g}" if a.ndim == 0 else np.array2string(a, separator=", ")


def check_robot(spec: GaitSpec, desc: RobotDescription, via: str = "[model]") -> None:
    """Raise :class:`RobotMismatchError` naming the first ``[robot]`` field that lies outside
    :data:`ROBOT_TOLERANCES` of ``desc``, with both values."""
    r = spec.robot
    J, Jd = np.asarray(r.inertia_kgm2), desc.inertia_kgm2
    off = ~np.eye(3, dtype=bool)
    pairs = {
        "mass_kg": (r.mass_kg, desc.mass_kg),
        "inertia_kgm2 diagonal": (np.diag(J), np.diag(Jd)),
        "inertia_kgm2 off-diagonal": (J[off], Jd[off]),
        "com_height_m": (r.com_height_m, desc.com_height_m),
        "foot_offsets_m": (r.foot_offsets_m, desc.foot_offsets_m),
        "hip_offsets_m": (r.hip_offsets_m, desc.hip_offsets_m),
        "gravity_mps2": (r.gravity_mps2, desc.gravity_mps2),
    }
    for name, (given, derived) in pairs.items():
        kind, tol = ROBOT_TOLERANCES[name]
        if not _close(kind, tol, given, derived):
            raise RobotMismatchError(
                f"[robot] {name} = {_show(given)} disagrees with {desc.source} ({via}): "
                f"{_show(derived)} (tolerance {tol:g}, {kind}); write the model's values "
                "into [robot] (`robustgait robot describe MODEL` prints them)"
            )
