"""The fall criterion on another A1 description (trap 28): only real contacts count, and a
lower-calf capsule that reaches the foot is part of the foot."""

from __future__ import annotations

import mujoco
import numpy as np

from robustgait.sim.a1 import a1_mjcf
from robustgait.sim.measure import FALL_PENETRATION_TOL_M, SRBMeasure
from tests.reference.measure import leg_reach

FOOT_SINK_M = 0.01  # Menagerie's soft feet sink about 1 cm while standing (trap 28)
MJCF_DIGITS_RTOL = 5e-6  # blocks_mjcf writes 6 significant digits; MjSpec takes full floats


def _long_calf_model() -> mujoco.MjModel:
    """Our MJCF with each calf capsule reaching the foot sphere's bottom, like Menagerie's."""
    xml = a1_mjcf()
    old = 'size="0.012" fromto="0 0 0 0 0 -0.14"'
    assert xml.count(old) == 4
    return mujoco.MjModel.from_xml_string(xml.replace(old, 'size="0.012" fromto="0 0 0 0 0 -0.22"'))


def _standing(model: mujoco.MjModel, sink_m: float) -> mujoco.MjData:
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    mujoco.mj_forward(model, data)
    meas = SRBMeasure(model)
    lowest = float(np.min(meas.feet(data)[:, 2])) - meas.foot_radius_m
    data.qpos[2] -= lowest + sink_m
    mujoco.mj_forward(model, data)
    return data


def _calf_contact_depths(model, data) -> list[float]:
    calf = {mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"{leg}_calf") for leg in
            ("FR", "FL", "RR", "RL")}  # fmt: skip
    return [
        float(data.contact.dist[i])
        for i in range(data.ncon)
        if {int(data.contact.geom1[i]), int(data.contact.geom2[i])} & calf
    ]


def test_a_calf_capsule_at_the_foot_is_not_a_fall() -> None:
    model = _long_calf_model()
    data = _standing(model, FOOT_SINK_M)
    depths = _calf_contact_depths(model, data)
    assert depths and min(depths) < -FALL_PENETRATION_TOL_M  # the capsule really touches
    assert SRBMeasure(model).ground_touches(data)[0] == -1


def test_the_trunk_on_the_ground_is_a_fall() -> None:
    model = _long_calf_model()
    data = _standing(model, FOOT_SINK_M)
    data.qpos[2] = 0.05  # trunk box (half height 0.057 m) sunk into the floor
    mujoco.mj_forward(model, data)
    g, _, _ = SRBMeasure(model).ground_touches(data)
    assert mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) == "trunk"


def test_contacts_inside_a_geom_margin_are_not_a_fall() -> None:
    xml = a1_mjcf().replace(
        '<geom name="trunk" type="box" size="0.1335 0.097 0.057"/>',
        '<geom name="trunk" type="box" size="0.1335 0.097 0.057" margin="0.3"/>',
    )
    model = mujoco.MjModel.from_xml_string(xml)
    data = _standing(model, 0.0)
    trunk = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "trunk")
    margin_contacts = [
        i for i in range(data.ncon) if trunk in (data.contact.geom1[i], data.contact.geom2[i])
    ]
    assert margin_contacts and all(data.contact.dist[i] > 0 for i in margin_contacts)
    assert SRBMeasure(model).ground_touches(data)[0] == -1


def test_another_mjcf_gets_the_same_terrain_and_payload(tmp_path) -> None:
    """--model: a copy of our MJCF, scene built with MjSpec, equals our own scene."""
    from robustgait.sim.a1 import Payload, load_model, load_scene
    from robustgait.sim.terrain import BlockTerrain

    path = tmp_path / "a1_copy.xml"
    path.write_text(a1_mjcf())
    terrain, payload = BlockTerrain(length_m=2.0, seed=4), Payload(mass_kg=4.54)
    ours = load_model(terrain=terrain, payload=payload)
    theirs = load_scene(path, terrain=terrain, payload=payload)
    assert theirs.ngeom == ours.ngeom and theirs.nbody == ours.nbody
    np.testing.assert_allclose(theirs.body_subtreemass[1], ours.body_subtreemass[1], rtol=1e-12)
    for g in range(ours.ngeom):
        name = mujoco.mj_id2name(ours, mujoco.mjtObj.mjOBJ_GEOM, g)
        if name and name.startswith("block_"):
            h = mujoco.mj_name2id(theirs, mujoco.mjtObj.mjOBJ_GEOM, name)
            np.testing.assert_allclose(theirs.geom_size[h], ours.geom_size[g], MJCF_DIGITS_RTOL)
            np.testing.assert_allclose(theirs.geom_pos[h], ours.geom_pos[g], MJCF_DIGITS_RTOL)


def test_one_legs_reach_equals_the_vector_of_all() -> None:
    model = _long_calf_model()
    data = _standing(model, FOOT_SINK_M)
    data.qpos[7:] += np.linspace(-0.3, 0.3, 12)
    mujoco.mj_forward(model, data)
    meas = SRBMeasure(model)
    reach = leg_reach(meas, data)
    assert [meas.leg_reach_of(data, leg) for leg in range(4)] == reach.tolist()
