"""The project's A1 model against reference/a1_facts.md, and its scenes."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import mujoco
import numpy as np
import pytest

from robustgait.model.a1_names import JOINT_NAMES, LEGS
from robustgait.sim.a1 import (
    A1Params,
    ModelConfigError,
    Payload,
    a1_mjcf,
    load_model,
)
from robustgait.sim.terrain import BlockTerrain, TerrainConfigError, generate_blocks
from robustgait.spec import load_spec
from tests.reference.contacts import ground_contacts

# Facts §3/§9: MEN's total mass, measured with MuJoCo 4.0.1.
FACTS_MASS_KG = 12.453
RTOL_MASS = 5e-3  # acceptance: within 0.5 %
# Facts §9: composite inertia about the COM, trunk frame, keyframe "home".
FACTS_COMPOSITE_DIAG = np.array([0.14107, 0.36719, 0.39964])
FACTS_COMPOSITE_IXZ = -0.009661
RTOL_INERTIA = 0.05  # acceptance: within 5 %
# Facts §9: COM offset from the trunk origin at the keyframe.
FACTS_COM_OFFSET_M = np.array([-0.011275, 0.001552, -0.019596])
ATOL_COM_M = 1e-4  # the facts print 6 decimals; 0.1 mm leaves room for their rounding
ATOL_GEOM_M = 1e-9  # kinematic constants are written with 10 significant digits
FOOT_PENETRATION_M = 0.03  # trap 13: the calf must clear the ground at 3 cm
MUJOCO_DEFAULT_SOLIMP = np.array([0.9, 0.95, 0.001, 0.5, 2.0])
MUJOCO_DEFAULT_SOLREF = np.array([0.02, 1.0])


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return load_model()


@pytest.fixture(scope="module")
def home(model: mujoco.MjModel) -> mujoco.MjData:
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    mujoco.mj_forward(model, data)
    return data


def _composite_inertia(model: mujoco.MjModel, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
    """Robot COM (world) and inertia about it in the trunk frame, summed body by body."""
    mass = model.body_mass[1:]
    com = (mass[:, None] * data.xipos[1:]).sum(axis=0) / mass.sum()
    inertia = np.zeros((3, 3))
    for b in range(1, model.nbody):
        R = data.ximat[b].reshape(3, 3)  # principal-axes frame of body b
        r = data.xipos[b] - com
        inertia += R @ np.diag(model.body_inertia[b]) @ R.T
        inertia += model.body_mass[b] * (r @ r * np.eye(3) - np.outer(r, r))
    R_trunk = data.xmat[model.body("trunk").id].reshape(3, 3)
    return com, R_trunk.T @ inertia @ R_trunk


def test_dimensions_and_names(model: mujoco.MjModel) -> None:
    assert (model.nq, model.nv, model.nu) == (19, 18, 12)
    assert model.nbody == 14  # world, trunk, 4 x (hip, thigh, calf), as facts §1
    for leg in LEGS:
        for part in ("hip", "thigh", "calf"):
            assert model.body(f"{leg}_{part}").id > 0
        assert model.geom(f"{leg}_foot").size[0] == pytest.approx(0.02)
        site, foot = model.site(f"{leg}_foot"), model.geom(f"{leg}_foot")
        # the foot site sits at the foot sphere's centre, on the calf (facts §1)
        assert site.bodyid[0] == foot.bodyid[0] == model.body(f"{leg}_calf").id
        np.testing.assert_array_equal(site.pos, foot.pos)
    for i, name in enumerate(JOINT_NAMES):
        joint = model.joint(name)
        assert joint.dofadr[0] == 6 + i  # qvel order FR, FL, RR, RL x (hip, thigh, calf)
        assert joint.qposadr[0] == 7 + i
        assert model.actuator_trnid[i, 0] == joint.id
    assert model.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE


def test_total_mass(model: mujoco.MjModel) -> None:
    total = float(model.body_mass.sum())
    assert total == pytest.approx(FACTS_MASS_KG, rel=RTOL_MASS)
    assert A1Params().total_mass_kg == pytest.approx(total, abs=1e-12)


def test_kinematics(model: mujoco.MjModel, home: mujoco.MjData) -> None:
    for leg in LEGS:
        sx = 1.0 if leg[0] == "F" else -1.0
        sy = -1.0 if leg[1] == "R" else 1.0
        np.testing.assert_allclose(
            model.body(f"{leg}_hip").pos, [sx * 0.183, sy * 0.047, 0], atol=ATOL_GEOM_M
        )
        np.testing.assert_allclose(
            model.body(f"{leg}_thigh").pos, [0, sy * 0.08505, 0], atol=ATOL_GEOM_M
        )
        np.testing.assert_allclose(model.body(f"{leg}_calf").pos, [0, 0, -0.2], atol=ATOL_GEOM_M)
        np.testing.assert_allclose(model.site(f"{leg}_foot").pos, [0, 0, -0.2], atol=ATOL_GEOM_M)
        np.testing.assert_allclose(model.geom(f"{leg}_foot").pos, [0, 0, -0.2], atol=ATOL_GEOM_M)
        # Facts §9: foot centres relative to the trunk origin at the keyframe.
        foot = home.site(f"{leg}_foot").xpos - home.body("trunk").xpos
        np.testing.assert_allclose(foot, [sx * 0.183, sy * 0.13205, -0.248644], atol=1e-6)


def test_composite_inertia_matches_facts(model: mujoco.MjModel, home: mujoco.MjData) -> None:
    com, inertia = _composite_inertia(model, home)
    np.testing.assert_allclose(com - home.body("trunk").xpos, FACTS_COM_OFFSET_M, atol=ATOL_COM_M)
    np.testing.assert_allclose(np.diag(inertia), FACTS_COMPOSITE_DIAG, rtol=RTOL_INERTIA)
    assert inertia[0, 2] == pytest.approx(FACTS_COMPOSITE_IXZ, rel=RTOL_INERTIA)
    # The same number from MuJoCo's own composite quantity: subtree COM of the trunk.
    np.testing.assert_allclose(home.subtree_com[model.body("trunk").id], com, atol=1e-12)


def test_joints_actuators_options(model: mujoco.MjModel) -> None:
    ranges = {
        "hip": (-0.802851, 0.802851),
        "thigh": (-1.0472, 4.18879),
        "calf": (-2.69653, -0.916298),
    }
    axes = {"hip": (1, 0, 0), "thigh": (0, 1, 0), "calf": (0, 1, 0)}
    for name in JOINT_NAMES:
        part = name.split("_")[1]
        joint = model.joint(name)
        assert joint.limited[0]
        np.testing.assert_allclose(joint.range, ranges[part], atol=1e-9)
        np.testing.assert_allclose(model.jnt_axis[joint.id], axes[part])
        dof = joint.dofadr[0]
        assert model.dof_armature[dof] == pytest.approx(0.01)
        assert model.dof_frictionloss[dof] == pytest.approx(0.2)
        assert model.dof_damping[dof] == pytest.approx(0.01)  # torque control: see A1Params
    np.testing.assert_allclose(model.actuator_ctrlrange, np.tile([-33.5, 33.5], (12, 1)))
    assert np.all(model.actuator_ctrllimited)
    np.testing.assert_allclose(model.actuator_gear[:, 0], 1.0)
    assert np.all(model.actuator_gaintype == mujoco.mjtGain.mjGAIN_FIXED)
    assert np.all(model.actuator_biastype == mujoco.mjtBias.mjBIAS_NONE)  # a motor, not a servo
    assert model.opt.timestep == pytest.approx(0.001)
    assert model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC


def test_home_keyframe(model: mujoco.MjModel) -> None:
    key = model.key("home")
    np.testing.assert_allclose(key.qpos[:7], [0, 0, 0.27, 1, 0, 0, 0])
    np.testing.assert_allclose(key.qpos[7:], np.tile([0.0, 0.9, -1.8], 4))


def test_foot_contact_is_default_stiffness(model: mujoco.MjModel) -> None:
    """Trap 13: the foot keeps MuJoCo's default softness; its friction wins over the floor's."""
    floor = model.geom("floor")
    for leg in LEGS:
        foot = model.geom(f"{leg}_foot")
        np.testing.assert_allclose(foot.solimp, MUJOCO_DEFAULT_SOLIMP)
        np.testing.assert_allclose(foot.solref, MUJOCO_DEFAULT_SOLREF)
        assert foot.priority[0] > floor.priority[0]
        assert foot.friction[0] == pytest.approx(0.8)


def test_calf_clears_ground_with_3cm_foot_penetration(model: mujoco.MjModel) -> None:
    """Trap 13: at the standing pose only the feet touch, even 3 cm deep."""
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    mujoco.mj_forward(model, data)
    foot_bottom = data.site_xpos[model.site("FR_foot").id, 2] - 0.02
    data.qpos[2] -= foot_bottom + FOOT_PENETRATION_M
    mujoco.mj_forward(model, data)
    assert data.ncon >= 4  # all four feet are in contact ...
    assert ground_contacts(model, data) == []  # ... and nothing else


def test_heavier_trunk_and_friction_from_record() -> None:
    base = A1Params()
    heavy = replace(base, trunk=replace(base.trunk, mass_kg=6.0), foot_friction=0.5)
    model = load_model(heavy)
    assert model.body("trunk").mass[0] == pytest.approx(6.0)
    assert model.geom("FL_foot").friction[0] == pytest.approx(0.5)


def test_payload_adds_mass_without_joints() -> None:
    payload = Payload(mass_kg=3.0)
    model = load_model(payload=payload)
    assert (model.nq, model.nv, model.nu) == (19, 18, 12)
    assert model.body_mass.sum() == pytest.approx(FACTS_MASS_KG + 3.0, rel=1e-9)
    assert model.body("payload").parentid[0] == model.body("trunk").id
    assert "payload" not in a1_mjcf(payload=Payload(mass_kg=0.0))


def test_block_terrain_is_seeded_and_in_bounds() -> None:
    terrain = BlockTerrain(seed=3)
    a, b = generate_blocks(terrain), generate_blocks(terrain)
    np.testing.assert_array_equal(a.centre_m, b.centre_m)
    c = generate_blocks(BlockTerrain(seed=4))
    assert not np.array_equal(a.centre_m[:, :2], c.centre_m[:, :2])
    assert len(a) == terrain.n_blocks
    x = a.centre_m[:, 0]
    assert x.min() >= terrain.start_x_m and x.max() <= terrain.start_x_m + terrain.length_m
    assert terrain.length_m == 30.0
    np.testing.assert_allclose(2 * a.half_size_m[:, 2], 0.05)  # 5 cm blocks by default
    np.testing.assert_allclose(a.centre_m[:, 2], a.half_size_m[:, 2])  # resting on the floor
    assert a.height_at(*a.centre_m[0, :2]) == pytest.approx(0.05)
    assert a.height_at(0.0, 0.0) == 0.0  # the robot's start is clear


def test_rough_scene_loads_and_robot_stands_clear() -> None:
    terrain = BlockTerrain(length_m=5.0, seed=1)
    model = load_model(terrain=terrain)
    n_blocks = sum(1 for g in range(model.ngeom) if (model.geom(g).name or "").startswith("block_"))
    assert n_blocks == terrain.n_blocks
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    mujoco.mj_forward(model, data)
    assert data.ncon == 0  # feet 1.36 mm above the floor, no block under the robot


@pytest.mark.parametrize(
    ("make", "field"),
    [
        (lambda: Payload(mass_kg=-1.0), "mass_kg"),
        (lambda: BlockTerrain(length_m=0.0), "length_m"),
        (lambda: BlockTerrain(length_m=-3.0), "length_m"),
        (lambda: BlockTerrain(coverage=1.5), "coverage"),
        (lambda: A1Params(calf_capsule_end_m=0.2), "calf_capsule_end_m"),
        (lambda: A1Params(timestep_s=0.0), "timestep_s"),
    ],
)
def test_bad_input_raises_value_error(make, field: str) -> None:
    with pytest.raises(ValueError, match=field) as info:
        make()
    assert isinstance(info.value, ModelConfigError | TerrainConfigError)
    assert "\n" not in str(info.value)  # one line: field and fix


# ----------------------------------------------------------------------- SRB spec vs MJCF
# the A1's specs: the other robots' ([model]) are checked against theirs by robustgait.validation
GAIT_SPECS = [
    p for p in sorted((Path(__file__).resolve().parents[1] / "gaits").rglob("*.toml"))
    if "[model]" not in p.read_text()
]  # fmt: skip
RTOL_SPEC_MASS = 1e-3  # the specs write the mass with 5 significant digits
RTOL_SPEC_INERTIA_DIAG = 0.01  # specs write facts §9's 5-digit values; the pose is the same
ATOL_SPEC_INERTIA_OFFDIAG = 1e-4  # kg m^2: products of inertia printed to 1e-6 .. 1e-5
ATOL_SPEC_OFFSET_M = 1e-3  # foot and hip offsets printed to 0.01 mm; 1 mm is far below a step
# The specs take the keyframe's COM z (facts §9), whose feet hover 1.36 mm above the floor
# (facts §8); standing on the floor the COM is that much lower, and the foot sinks < 1 mm.
ATOL_SPEC_COM_HEIGHT_M = 2.5e-3


@pytest.mark.parametrize("path", GAIT_SPECS, ids=[p.stem for p in GAIT_SPECS])
def test_gait_spec_srb_parameters_match_the_mjcf(
    path: Path, model: mujoco.MjModel, home: mujoco.MjData
) -> None:
    """The template of every gait spec (mass, composite inertia about the COM in the standing
    pose, nominal foot offsets, COM height) is the MuJoCo robot's, so K and the orbit
    synthesized on the template apply to the full-order validation."""
    robot = load_spec(path).robot
    assert robot.mass_kg == pytest.approx(float(model.body_mass.sum()), rel=RTOL_SPEC_MASS)
    com, inertia = _composite_inertia(model, home)
    spec_inertia = np.asarray(robot.inertia_kgm2)
    np.testing.assert_allclose(np.diag(spec_inertia), np.diag(inertia), rtol=RTOL_SPEC_INERTIA_DIAG)
    off = ~np.eye(3, dtype=bool)
    np.testing.assert_allclose(spec_inertia[off], inertia[off], atol=ATOL_SPEC_INERTIA_OFFDIAG)
    R = home.xmat[model.body("trunk").id].reshape(3, 3)
    feet = np.array([home.site(f"{leg}_foot").xpos for leg in LEGS])
    np.testing.assert_allclose(
        np.asarray(robot.foot_offsets_m), ((feet - com) @ R)[:, 0:2], atol=ATOL_SPEC_OFFSET_M
    )
    if hasattr(robot, "hip_offsets_m"):
        hips = np.array([home.body(f"{leg}_hip").xpos for leg in LEGS])
        np.testing.assert_allclose(
            np.asarray(robot.hip_offsets_m), (hips - com) @ R, atol=ATOL_SPEC_OFFSET_M
        )
    foot_bottom = feet[:, 2].min() - model.geom("FR_foot").size[0]
    assert robot.com_height_m == pytest.approx(com[2] - foot_bottom, abs=ATOL_SPEC_COM_HEIGHT_M)
