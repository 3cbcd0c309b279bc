"""Scenes of the A1: our own model or another MJCF, with the floor, the block terrain and the
payload, the name checks of :mod:`robustgait.model.a1_names`.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import mujoco

from robustgait.model.a1_names import check_a1_names
from robustgait.sim.a1.checks import check_floor, check_torque_motors
from robustgait.sim.a1.mjcf import a1_mjcf
from robustgait.sim.a1.params import A1Params, Payload
from robustgait.sim.robot.canonical import RobotSource, canonical_spec, compile_spec
from robustgait.sim.terrain import BlockTerrain, generate_blocks

__all__ = ["check_scene", "load_model", "load_scene"]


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
    source: RobotSource | str | Path | None = None,
    *,
    terrain: BlockTerrain | None = None,
    payload: Payload | None = None,
) -> mujoco.MjModel:
    """The scene on our own model (``source`` None) or on any quadruped MJCF.

    Another MJCF (a :class:`~robustgait.sim.robot.canonical.RobotSource`, or a path taken as
    it is) is described and given the stack's names by
    :func:`~robustgait.sim.robot.canonical.canonical_spec`, whose checks refuse what the stack
    cannot run with one line; it gets the same block terrain (world boxes named ``block_NNNN``,
    colliding with the robot only) and payload (a welded box body ``payload`` resting on the
    top of that robot's trunk), added with ``mujoco.MjSpec``.
    """
    if source is None:
        return load_model(terrain=terrain, payload=payload)
    if not isinstance(source, RobotSource):
        source = RobotSource(str(source))
    mspec, desc, _ = canonical_spec(source)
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
        # the box rests on this robot's trunk (Payload's default height is the A1's top face)
        top = desc.trunk_top_m + payload.half_size_m[2]
        payload = replace(payload, pos_m=(payload.pos_m[0], payload.pos_m[1], top))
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
    model = compile_spec(mspec, source.label)
    check_scene(model, source.label)
    return model
