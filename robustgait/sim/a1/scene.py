"""Scenes of the A1: our own model or another MJCF, with the floor, the block terrain and the
payload, the name checks of :mod:`robustgait.model.a1_names`.
"""

from __future__ import annotations

from pathlib import Path

import mujoco

from robustgait.model.a1_names import ModelNameError, check_a1_names
from robustgait.sim.a1.checks import check_floor, check_torque_motors
from robustgait.sim.a1.mjcf import a1_mjcf
from robustgait.sim.a1.params import A1Params, Payload
from robustgait.sim.terrain import BlockTerrain, generate_blocks

__all__ = ["check_scene", "load_model", "load_scene"]


def _one_line(exc: BaseException, default: str) -> str:
    """MuJoCo's multi-line message (an XML error puts the line number on its second line) as
    one line."""
    text = " ".join(line.strip() for line in str(exc).splitlines() if line.strip())
    return text or default


def check_scene(model: mujoco.MjModel, source: str = "the A1 model") -> None:
    """Every check an A1 scene must pass: the names, torque motors and a floor under the feet
    (:mod:`robustgait.sim.a1.checks`); one-line errors that name the fix."""
    check_a1_names(model, source)
    check_torque_motors(model, source)
    check_floor(model, source)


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
    so that a missing one is a one-line :class:`ModelNameError`; its actuators must be torque
    motors and a floor must lie under its feet (:func:`check_scene`).
    """
    if model_path is None:
        return load_model(terrain=terrain, payload=payload)
    path = Path(model_path)
    mspec = read_mjcf(path, f"--model {path}")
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
        raise ModelNameError(
            f"--model {path}: does not compile ({_one_line(exc, 'compile error')})"
        ) from None
    check_scene(model, str(path))
    return model


def read_mjcf(path: Path, label: str) -> mujoco.MjSpec:
    """The MjSpec of an MJCF file; :class:`ModelNameError` (one line, ``label`` first, the
    parser's line number kept) for a missing or unparsable file."""
    if not Path(path).is_file():
        raise ModelNameError(f"{label}: no such MJCF file; pass the path of an A1 .xml")
    try:
        return mujoco.MjSpec.from_file(str(path))
    except ValueError as exc:
        raise ModelNameError(
            f"{label}: not a loadable MJCF ({_one_line(exc, 'parse error')})"
        ) from None
