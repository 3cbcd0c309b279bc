"""Another A1 description (``--model``): what the scene checks refuse, and foot forces on a
model whose lower calf carries the load.

Every model here is our own MJCF with one change made in the test (no download): position
servos as MuJoCo Menagerie ships them, a motor with another gain, no floor, a floor the feet
do not collide with, a malformed file, a calf capsule that reaches below the foot sphere.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest
from typer.testing import CliRunner

from robustgait.cli import app
from robustgait.sim.a1 import a1_mjcf, check_scene, load_model, load_scene
from robustgait.sim.measure import SRBMeasure
from robustgait.sim.robot.checks import RobotCheckError
from tests.conftest import PAPER_SPEC
from tests.reference.contacts import foot_forces_world

FLOOR = '<geom name="floor" type="plane" size="0 0 0.05" material="grid" contype="0" conaffinity="1"/>'  # noqa: E501
WEIGHT_RTOL = 0.01  # 0.5 s of a stiff joint hold settles the trunk; the rest is its sway
FORCE_ATOL_N = 1e-9  # the same three products per contact, summed in another order


def _motor(joint: str) -> str:
    return f'<motor name="{joint.removesuffix("_joint")}" joint="{joint}" class="a1"/>'


def _write(tmp_path: Path, xml: str) -> Path:
    path = tmp_path / "a1_other.xml"
    path.write_text(xml)
    return path


def _servos(xml: str, tag: str) -> str:
    """Every motor replaced by ``tag`` (a servo element with its gains), as Menagerie has them."""
    for leg in ("FR", "FL", "RR", "RL"):
        for part in ("hip", "thigh", "calf"):
            joint = f"{leg}_{part}_joint"
            xml = xml.replace(_motor(joint), f'<{tag} name="{leg}_{part}" joint="{joint}"/>')
    return xml


def test_our_own_scene_passes_every_check() -> None:
    check_scene(load_model())


@pytest.mark.parametrize(
    ("tag", "needle"),
    [
        ('position kp="100"', "position servo (biastype affine"),
        ('velocity kv="2"', "velocity servo"),
        ('general dyntype="filter" dynprm="0.02"', "activation dynamics (filter)"),
    ],
)
def test_a_servo_is_refused(tmp_path, tag, needle) -> None:
    path = _write(tmp_path, _servos(a1_mjcf(), tag))
    with pytest.raises(RobotCheckError) as exc:
        load_scene(path)
    msg = str(exc.value)
    assert needle in msg and "FR_hip_joint" in msg and "<motor" in msg and "convert" in msg


@pytest.mark.parametrize(
    "tag",
    ['motor gear="2" ctrlrange="-16.75 16.75"', 'general gainprm="10" ctrlrange="-3.35 3.35"'],
)
def test_a_scaled_torque_motor_becomes_a_unit_motor_with_the_same_limit(tmp_path, tag) -> None:
    """A motor whose gain or gear is not 1 still is a torque motor: the scene rebuilds it with
    gain and gear 1 and ctrlrange = its torque limit (33.5 N m either way), so ctrl = tau."""
    model = load_scene(_write(tmp_path, _servos(a1_mjcf(), tag)))
    np.testing.assert_array_equal(model.actuator_gear[:, 0], 1.0)
    np.testing.assert_array_equal(model.actuator_gainprm[:, 0], 1.0)
    np.testing.assert_allclose(model.actuator_ctrlrange, [[-33.5, 33.5]] * 12, rtol=1e-12)


def test_a_scene_without_a_floor_is_refused(tmp_path) -> None:
    xml = a1_mjcf()
    assert FLOOR in xml
    with pytest.raises(RobotCheckError, match="no ground under the FR foot.*add a floor"):
        load_scene(_write(tmp_path, xml.replace(FLOOR, "")))


def test_a_floor_the_feet_do_not_collide_with_is_refused(tmp_path) -> None:
    visual_only = FLOOR.replace('conaffinity="1"', 'conaffinity="0"')
    with pytest.raises(RobotCheckError, match="no ground under"):
        load_scene(_write(tmp_path, a1_mjcf().replace(FLOOR, visual_only)))


def test_a_box_floor_counts_as_ground(tmp_path) -> None:
    box = '<geom name="slab" type="box" size="3 3 0.1" pos="0 0 -0.1" contype="0" conaffinity="1"/>'
    model = load_scene(_write(tmp_path, a1_mjcf().replace(FLOOR, box)))
    assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "slab") >= 0


def test_a_floor_beside_the_robot_is_not_under_its_feet(tmp_path) -> None:
    aside = '<geom name="patch" type="plane" size="0.3 0.3 0.05" pos="5 0 0" conaffinity="1"/>'
    with pytest.raises(RobotCheckError, match="no ground under"):
        load_scene(_write(tmp_path, a1_mjcf().replace(FLOOR, aside)))


def test_malformed_xml_keeps_its_line_number(tmp_path) -> None:
    lines = a1_mjcf().splitlines()
    lines[2] = lines[2].replace("/>", ">", 1)  # an unclosed <option> on line 3
    path = _write(tmp_path, "\n".join(lines))
    with pytest.raises(ValueError) as exc:
        load_scene(path)
    msg = str(exc.value)
    assert "\n" not in msg and "Line number=3" in msg, msg


def _cli_error(*args: str) -> str:
    r = CliRunner().invoke(app, ["validate", str(PAPER_SPEC), *args])
    assert r.exit_code == 2, r.output
    lines = [ln for ln in r.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), r.output
    return lines[0]


def test_the_cli_refuses_position_servos_in_one_line(tmp_path) -> None:
    path = _write(tmp_path, _servos(a1_mjcf(), 'position kp="100"'))
    line = _cli_error("--out", str(tmp_path), "--plant", "a1", "--scenario", "flat",
                      "--model", str(path))  # fmt: skip
    assert "position servo" in line


def test_the_cli_refuses_a_scene_without_floor_in_one_line(tmp_path) -> None:
    path = _write(tmp_path, a1_mjcf().replace(FLOOR, ""))
    line = _cli_error("--out", str(tmp_path), "--plant", "a1", "--scenario", "flat",
                      "--model", str(path))  # fmt: skip
    assert "no ground under" in line


# ----------------------------------------------------------------------------- foot forces
def _calf_loaded_model() -> mujoco.MjModel:
    """Our MJCF with each calf capsule reaching 1.2 cm below the foot sphere: standing, the
    lower calf carries the whole load inside the foot zone and the foot geom none of it."""
    xml = a1_mjcf()
    old = 'size="0.012" fromto="0 0 0 0 0 -0.14"'
    assert xml.count(old) == 4
    return mujoco.MjModel.from_xml_string(xml.replace(old, 'size="0.012" fromto="0 0 0 0 0 -0.22"'))


def _stand(model: mujoco.MjModel, seconds: float = 0.5) -> mujoco.MjData:
    """Hold the home joint angles with a stiff PD law until the robot stands still."""
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    home = model.key_qpos[0, 7:].copy()
    for _ in range(int(seconds / model.opt.timestep)):
        data.ctrl[:] = 200.0 * (home - data.qpos[7:]) - 5.0 * data.qvel[6:]
        mujoco.mj_step(model, data)
    return data


def _foot_geom_share(model: mujoco.MjModel, data: mujoco.MjData) -> float:
    """Vertical force on the foot geoms alone (what a foot-geom-only sum would report)."""
    feet = {mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"{g}_foot")
            for g in ("FR", "FL", "RR", "RL")}  # fmt: skip
    wrench, total = np.zeros(6), 0.0
    for i in range(data.ncon):
        if {int(data.contact.geom1[i]), int(data.contact.geom2[i])} & feet:
            mujoco.mj_contactForce(model, data, i, wrench)
            total += wrench[0]
    return total


@pytest.mark.parametrize("cone", ["elliptic", "pyramidal"])
def test_a_calf_loaded_foot_carries_the_weight(cone: str) -> None:
    model = _calf_loaded_model()
    if cone == "pyramidal":  # the Python path of SRBMeasure.scan_contacts
        model.opt.cone = mujoco.mjtCone.mjCONE_PYRAMIDAL
    meas = SRBMeasure(model)
    assert meas.compiled_contacts == (cone == "elliptic")
    data = _stand(model)
    weight_N = meas.mass_kg * -model.opt.gravity[2]
    assert _foot_geom_share(model, data) < 0.5 * weight_N  # the calf carries the load
    f = np.zeros((4, 3))
    meas.scan_contacts(data, f)
    assert f[:, 2].sum() == pytest.approx(weight_N, rel=WEIGHT_RTOL)
    assert np.all(f[:, 2] > 0.1 * weight_N)  # every leg stands, none is read as swinging
    np.testing.assert_allclose(f, foot_forces_world(model, data), rtol=0, atol=FORCE_ATOL_N)


# ----------------------------------------------------------------------------- convert
def _menagerie_like(tmp_path: Path) -> Path:
    """Our MJCF as Menagerie ships an A1: position servos (in another order, with a force
    range), unnamed foot spheres without sites, unnamed bodies, no floor."""
    import re

    xml = a1_mjcf().replace(FLOOR, "")
    xml = re.sub(r'<geom name="\w\w_foot" class="foot"', '<geom class="foot"', xml)
    xml = re.sub(r'<body name="\w\w_(calf|hip)"', "<body", xml)
    xml = re.sub(r'\s*<site name="\w\w_foot"[^>]*/>', "", xml)
    motors = re.findall(r'    <motor name="(\w+)" joint="(\w+)" class="a1"/>\n', xml)
    assert len(motors) == 12
    servos = "".join(f'    <position name="{n}" joint="{j}" kp="100" forcerange="-30 30"/>\n'
                     for n, j in reversed(motors))  # fmt: skip
    xml = re.sub(r'(    <motor name="\w+" joint="\w+" class="a1"/>\n)+', servos, xml)
    return _write(tmp_path, xml)


def test_model_convert_makes_a_model_the_checks_accept(tmp_path) -> None:
    src, dst = _menagerie_like(tmp_path), tmp_path / "converted" / "a1.xml"
    with pytest.raises(ValueError):
        load_scene(src)
    dst.parent.mkdir()
    r = CliRunner().invoke(app, ["model", "convert", str(src), str(dst)])
    assert r.exit_code == 0, r.output
    assert "12 actuators turned into torque motors" in r.output and "floor" in r.output
    theirs, ours = load_scene(dst), load_model()
    np.testing.assert_array_equal(theirs.actuator_ctrlrange, np.tile([-30.0, 30.0], (12, 1)))
    # the same torque on the same state moves the same joints by the same generalized force
    for model in (theirs, ours):
        model.actuator_ctrlrange[:] = [-30.0, 30.0]
    tau = np.linspace(-20.0, 20.0, 12)
    forces = []
    for model in (theirs, ours):
        data = mujoco.MjData(model)
        mujoco.mj_resetDataKeyframe(model, data, 0)
        data.ctrl[:] = tau
        mujoco.mj_forward(model, data)
        forces.append(data.qfrc_actuator.copy())
    np.testing.assert_array_equal(forces[0], forces[1])
    np.testing.assert_array_equal(forces[0][6:], tau)


def test_model_convert_names_what_it_cannot_fix(tmp_path) -> None:
    src = _write(tmp_path, a1_mjcf().replace('"RL_calf_joint"', '"RL_knee"'))
    r = CliRunner().invoke(app, ["model", "convert", str(src), str(tmp_path / "out.xml")])
    lines = [ln for ln in r.output.splitlines() if ln.strip()]
    assert r.exit_code == 2 and len(lines) == 1 and "RL_calf_joint" in lines[0], r.output
    assert not (tmp_path / "out.xml").exists()
