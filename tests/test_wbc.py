"""Whole-body controller (eq. 31–33) on the project's A1, and the Bézier swing curves."""

from __future__ import annotations

import math
from dataclasses import replace

import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from robustgait.control.wbc import (
    WBCConfigError,
    WBCParams,
    WBCStatus,
    WBCTargets,
    WholeBodyController,
)
from robustgait.model.a1_names import LEGS
from robustgait.model.rotations import matrix_from_rpy, rpy_from_matrix
from robustgait.model.rotations import rotation_error as rotation_error_kernel
from robustgait.sim.a1 import (
    A1Params,
    Payload,
    load_model,
)
from tests.reference.contacts import foot_forces_world, ground_contacts
from tests.reference.swing import bezier, swing_curve

STAND_S = 2.0  # hold the robot for 2 s
HEIGHT_TOL_M = 0.01  # base height within 1 cm
TAU_TOL_NM = 1e-6  # DAQP primal tolerance (1e-6) on the simple torque bounds
CONE_TOL_N = 1e-6  # same tolerance on the friction-pyramid rows
NOSLIP_TOL = 1e-8  # m/s²; equality rows of an active-set solve hold to round-off (seen 3e-14)
NOSLIP_DENSE_TOL = 1e-7  # m/s²; re-derived with a dense inverse of mj_fullM, not the QP's factor
BACKEND_TAU_ATOL_NM = 1e-3  # PIQP is interior point (eps_abs 1e-8 on its scaled problem);
# facts §13 measured <= 3e-4 N m against an exact DAQP solve
FORCE_RMS_TOL_N = 2.0  # measured (after mj_step2) vs WBC forces once settled; seen ~0.1 N
SLIP_TOL_M = 5e-4  # after landing, stance feet may creep by contact softness, not slide
LANDED_S = 0.1  # the keyframe's feet start 1.36 mm up (facts §8); landing is over by then
SWING_TRACK_TOL_M = 0.01  # swing-foot tracking with K_P = 400, K_D = 40 over a 0.2 s swing
FD_STEP = 1e-6  # central differences on q for J̇q̇ (truncation ~1e-12, round-off ~1e-10)
FD_ATOL = 1e-8


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return load_model()


def _home(model: mujoco.MjModel) -> mujoco.MjData:
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    mujoco.mj_forward(model, data)
    return data


def _dense_noslip_residual(model: mujoco.MjModel, data: mujoco.MjData, out, stance) -> float:
    """|J_c q̈ + J̇_c q̇| with q̈ from a dense solve of eq. (31): independent of the QP build."""
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)
    gen = data.qfrc_passive - data.qfrc_bias
    gen[6:] += out.tau
    rows, jdq = [], []
    for k, leg in enumerate(LEGS):
        if not stance[k]:
            continue
        point = data.site(f"{leg}_foot").xpos - np.array([0.0, 0.0, 0.02])
        body = model.body(f"{leg}_calf").id
        J, Jd = np.zeros((3, model.nv)), np.zeros((3, model.nv))
        mujoco.mj_jac(model, data, J, None, point, body)
        mujoco.mj_jacDot(model, data, Jd, None, point, body)
        gen += J.T @ out.f[k]
        rows.append(J)
        jdq.append(Jd @ data.qvel)
    qacc = np.linalg.solve(M, gen)
    return float(np.max(np.abs(np.vstack(rows) @ qacc + np.concatenate(jdq))))


def test_standing_holds_and_satisfies_every_constraint(model: mujoco.MjModel) -> None:
    data = _home(model)
    wbc = WholeBodyController(model)
    targets = wbc.hold_targets(data)  # base target = the initial pose, f_des = m g / 4
    assert targets.f_des[:, 2] == pytest.approx(12.453 * 9.81 / 4)
    base0 = targets.base_pos.copy()
    foot_sites = [model.site(f"{leg}_foot").id for leg in LEGS]
    feet_landed = None
    c = wbc.params.mu / math.sqrt(2.0)
    n_steps = round(STAND_S / model.opt.timestep)
    worst = dict(tau=0.0, cone=0.0, fz=0.0, noslip=0.0, height=0.0, dense=0.0)
    bad: set[str] = set()
    force_err = []
    for i in range(n_steps):
        mujoco.mj_step1(model, data)
        out = wbc.step(data, targets)
        if i % 250 == 0:
            worst["dense"] = max(
                worst["dense"], _dense_noslip_residual(model, data, out, targets.stance)
            )
        data.ctrl[:] = out.tau
        mujoco.mj_step2(model, data)
        assert out.status == WBCStatus.SOLVED
        f = out.f
        worst["tau"] = max(worst["tau"], np.max(np.abs(out.tau)) - 33.5)
        worst["cone"] = max(worst["cone"], np.max(np.abs(f[:, :2]) - c * f[:, 2:3]))
        worst["fz"] = max(worst["fz"], -np.min(f[:, 2]), np.max(f[:, 2]) - wbc.params.f_max_N)
        worst["noslip"] = max(worst["noslip"], out.noslip_residual)
        worst["height"] = max(worst["height"], abs(wbc.base_position(data)[2] - base0[2]))
        bad.update(ground_contacts(model, data))
        if feet_landed is None and (i + 1) * model.opt.timestep >= LANDED_S:
            feet_landed = data.site_xpos[foot_sites].copy()
        if i * model.opt.timestep > 0.5:  # contact forces are read after mj_step2 (trap 14)
            force_err.append(foot_forces_world(model, data) - f)
    assert wbc.n_failures == 0
    assert worst["tau"] <= TAU_TOL_NM
    assert worst["cone"] <= CONE_TOL_N
    assert worst["fz"] <= CONE_TOL_N
    assert worst["noslip"] <= NOSLIP_TOL
    assert worst["dense"] <= NOSLIP_DENSE_TOL
    assert worst["height"] <= HEIGHT_TOL_M
    assert bad == set()  # no trunk / thigh / calf contact with the ground
    assert np.sqrt(np.mean(np.square(force_err))) <= FORCE_RMS_TOL_N
    slip = np.linalg.norm((data.site_xpos[foot_sites] - feet_landed)[:, :2], axis=1)
    assert np.max(slip) <= SLIP_TOL_M
    # Weight is carried: the summed measured normal force equals m g.
    assert foot_forces_world(model, data)[:, 2].sum() == pytest.approx(12.453 * 9.81, rel=0.01)


def test_backends_agree_on_one_state(model: mujoco.MjModel) -> None:
    data = _home(model)
    ref = WholeBodyController(model)
    targets = ref.hold_targets(data)
    for _ in range(100):  # a settled state with contact, not the keyframe
        ref.advance(data, targets)
    mujoco.mj_step1(model, data)
    tau = {}
    for backend in ("daqp", "piqp"):
        out = WholeBodyController(model, backend=backend).step(data, targets)
        assert out.status == WBCStatus.SOLVED
        tau[backend] = out.tau
    np.testing.assert_allclose(tau["piqp"], tau["daqp"], atol=BACKEND_TAU_ATOL_NM)


@pytest.mark.parametrize("base_output", ["com", "trunk"])
def test_prediction_matches_mujoco_in_free_air(base_output: str) -> None:
    """Without contact or dry friction, eq. (31)'s q̈ for the WBC's τ is MuJoCo's qacc."""
    model = load_model(replace(A1Params(), frictionloss_Nm=0.0))
    data = _home(model)
    data.qpos[2] = 1.0
    data.qvel[:] = np.random.default_rng(0).normal(0.0, 0.5, model.nv)
    mujoco.mj_forward(model, data)
    wbc = WholeBodyController(model, WBCParams(base_output=base_output))
    hold = wbc.hold_targets(data)
    targets = replace(hold, stance=np.zeros(4, bool), swing_pos=hold.swing_pos + 0.01)
    mujoco.mj_step1(model, data)
    out = wbc.step(data, targets)
    assert out.status == WBCStatus.SOLVED
    data.ctrl[:] = out.tau
    mujoco.mj_forward(model, data)
    assert data.ncon == 0
    np.testing.assert_allclose(out.qacc, data.qacc, atol=1e-9)


def test_com_bias_identity_matches_finite_differences(model: mujoco.MjModel) -> None:
    """J̇_com q̇ = g + J_com D⁻¹ F, used by the COM output (trap 15), against FD of J_com."""
    data = _home(model)
    data.qvel[:] = np.random.default_rng(1).normal(0.0, 1.0, model.nv)
    mujoco.mj_forward(model, data)
    trunk = model.body("trunk").id

    def jac_com(qpos: np.ndarray) -> np.ndarray:
        d = mujoco.MjData(model)
        d.qpos[:] = qpos
        mujoco.mj_forward(model, d)
        J = np.zeros((3, model.nv))
        mujoco.mj_jacSubtreeCom(model, d, J, trunk)
        return J

    q_plus, q_minus = data.qpos.copy(), data.qpos.copy()
    mujoco.mj_integratePos(model, q_plus, data.qvel, FD_STEP)
    mujoco.mj_integratePos(model, q_minus, data.qvel, -FD_STEP)
    fd = (jac_com(q_plus) - jac_com(q_minus)) / (2 * FD_STEP) @ data.qvel
    J = jac_com(data.qpos)
    X = np.zeros_like(J)
    mujoco.mj_solveM(model, data, X, J)
    identity = model.opt.gravity + X @ (data.qfrc_bias - data.qfrc_passive)
    np.testing.assert_allclose(identity, fd, atol=FD_ATOL)


def test_trot_step_tracks_swing_curve_and_lands(model: mujoco.MjModel) -> None:
    """Swing FR and RL on Bézier curves while FL, RR stand, then stand on all four."""
    data = _home(model)
    wbc = WholeBodyController(model)
    hold = wbc.hold_targets(data)
    for _ in range(200):
        wbc.advance(data, hold)
    swing_s, dt = 0.2, model.opt.timestep
    stance = np.array([False, True, True, False])
    p0 = hold.swing_pos.copy()
    p1 = p0 + np.array([0.03, 0.0, 0.0])
    p1[:, 2] = 0.02  # foot-sphere centre on the floor
    f_des = np.zeros((4, 3))
    f_des[stance, 2] = wbc.mass_kg * 9.81 / 2
    worst_track = 0.0
    for i in range(round(swing_s / dt)):
        s = (i + 1) * dt / swing_s
        pts = [swing_curve(p0[k], p1[k], 0.05, s, swing_s) for k in range(4)]
        targets = replace(
            hold,
            stance=stance,
            f_des=f_des,
            swing_pos=np.array([p.pos for p in pts]),
            swing_vel=np.array([p.vel for p in pts]),
            swing_acc=np.array([p.acc for p in pts]),
        )
        out = wbc.advance(data, targets)
        assert out.status == WBCStatus.SOLVED
        for k in np.flatnonzero(~stance):
            err = data.site_xpos[model.site(f"{LEGS[k]}_foot").id] - pts[k].pos
            worst_track = max(worst_track, float(np.linalg.norm(err)))
    assert worst_track <= SWING_TRACK_TOL_M
    land = replace(hold, stance=np.ones(4, bool))
    for _ in range(300):
        out = wbc.advance(data, land)
        assert out.status == WBCStatus.SOLVED
    assert abs(wbc.base_position(data)[2] - hold.base_pos[2]) <= HEIGHT_TOL_M
    assert ground_contacts(model, data) == []
    assert np.all(foot_forces_world(model, data)[:, 2] > 0)  # every foot carries load again


@pytest.mark.parametrize("backend", ["daqp", "piqp"])
def test_failed_solve_falls_back_and_is_counted(model: mujoco.MjModel, backend: str) -> None:
    """No torque and no normal force: the stance feet cannot be held, the QP is infeasible."""
    data = _home(model)
    weak = WBCParams(tau_max_Nm=1e-6, f_max_N=1e-6)
    wbc = WholeBodyController(model, weak, backend=backend)
    mujoco.mj_step1(model, data)
    hold = wbc.hold_targets(data)
    out = wbc.step(data, hold)
    assert out.status == WBCStatus.FALLBACK_GRAVITY  # nothing solved yet
    assert wbc.n_failures == 1 and np.all(np.abs(out.tau) <= 1e-6)
    air = replace(hold, stance=np.zeros(4, bool))  # no contact rows: always feasible
    assert wbc.step(data, air).status == WBCStatus.SOLVED
    out = wbc.step(data, hold)
    assert out.status == WBCStatus.FALLBACK_PREVIOUS
    assert wbc.n_failures == 2 and wbc.n_steps == 3
    assert np.isnan(out.delta_norm)


def test_bad_input_raises(model: mujoco.MjModel) -> None:
    with pytest.raises(WBCConfigError, match="mu"):
        WBCParams(mu=-0.1)
    with pytest.raises(WBCConfigError, match="gamma_delta"):
        WBCParams(gamma_delta=0.0)
    with pytest.raises(WBCConfigError, match="base_output"):
        WBCParams(base_output="foot")  # type: ignore[arg-type]
    with pytest.raises(WBCConfigError, match="backend"):
        WholeBodyController(model, backend="osqp")
    with pytest.raises(WBCConfigError, match="f_des"):
        WBCTargets(
            stance=np.ones(4, bool), f_des=np.zeros(12), base_pos=np.zeros(3), base_rpy=np.zeros(3)
        )
    with pytest.raises(WBCConfigError, match="base_pos"):
        WBCTargets(
            stance=np.ones(4, bool),
            f_des=np.zeros((4, 3)),
            base_pos=[0, 0, np.nan],
            base_rpy=np.zeros(3),
        )
    with pytest.raises(WBCConfigError, match="nv = 18"):
        WholeBodyController(mujoco.MjModel.from_xml_string("<mujoco><worldbody/></mujoco>"))
    assert issubclass(WBCConfigError, ValueError)


def test_rpy_round_trip() -> None:
    rpy = np.array([0.1, -0.3, 2.5])
    np.testing.assert_allclose(rpy_from_matrix(matrix_from_rpy(rpy)), rpy, atol=1e-12)
    quat = np.zeros(4)
    mujoco.mju_euler2Quat(quat, rpy, "XYZ")  # intrinsic ... = extrinsic Z-Y-X as used here
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, quat)
    np.testing.assert_allclose(R.reshape(3, 3), matrix_from_rpy(rpy), atol=1e-12)


def rotation_error(quat: np.ndarray, rpy_des: np.ndarray) -> np.ndarray:
    out = np.empty(3)
    rotation_error_kernel(quat, rpy_des, out)
    return out


def test_rotation_error_is_the_log_map() -> None:
    """The orientation output's error is the rotation vector of R R_desᵀ (world axes)."""
    rng = np.random.default_rng(3)
    for _ in range(5):
        rpy, rpy_des = rng.uniform(-1.2, 1.2, 3), rng.uniform(-1.2, 1.2, 3)
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, matrix_from_rpy(rpy).ravel())
        R_err = matrix_from_rpy(rpy) @ matrix_from_rpy(rpy_des).T
        expected = Rotation.from_matrix(R_err).as_rotvec()
        np.testing.assert_allclose(rotation_error(quat, rpy_des), expected, atol=1e-12)
        # -q is the same rotation: the shortest-rotation branch gives the same vector
        np.testing.assert_allclose(rotation_error(-quat, rpy_des), expected, atol=1e-12)


def test_standing_with_payload(model: mujoco.MjModel) -> None:
    """A 3 kg box on the trunk: f_des and the COM include it, the robot still holds."""
    heavy = load_model(payload=Payload(mass_kg=3.0))
    data = _home(heavy)
    wbc = WholeBodyController(heavy)
    assert wbc.mass_kg == pytest.approx(12.453 + 3.0)
    targets = wbc.hold_targets(data)
    for _ in range(500):
        assert wbc.advance(data, targets).status == WBCStatus.SOLVED
    assert abs(wbc.base_position(data)[2] - targets.base_pos[2]) <= HEIGHT_TOL_M
    assert foot_forces_world(heavy, data)[:, 2].sum() == pytest.approx(15.453 * 9.81, rel=0.02)


# ---------------------------------------------------------------- swing curves
P0 = np.array([0.2, -0.13, 0.02])
P1 = np.array([0.28, -0.12, 0.05])
APEX_M = 0.08
SWING_S = 0.15


def test_swing_curve_endpoints_and_apex() -> None:
    start, mid, end = (swing_curve(P0, P1, APEX_M, s, SWING_S) for s in (0.0, 0.5, 1.0))
    np.testing.assert_allclose(start.pos, P0, atol=1e-15)
    np.testing.assert_allclose(end.pos, P1, atol=1e-15)
    assert mid.pos[2] == pytest.approx(max(P0[2], P1[2]) + APEX_M)
    for point in (start, end):  # lift-off and touchdown at rest
        np.testing.assert_allclose(point.vel, 0.0, atol=1e-12)
        np.testing.assert_allclose(point.acc, 0.0, atol=1e-9)
    assert mid.vel[2] == pytest.approx(0.0, abs=1e-12)
    zs = [swing_curve(P0, P1, APEX_M, s, SWING_S).pos[2] for s in np.linspace(0, 1, 101)]
    assert max(zs) == pytest.approx(mid.pos[2])  # the apex is the highest point


def test_swing_curve_derivatives_match_finite_differences() -> None:
    h = 1e-6  # s; central differences, truncation ~h² * jerk
    for s in (0.1, 0.37, 0.62, 0.81):  # not at the apex s = 0.5, where the jerk jumps
        t = s * SWING_S
        at = [swing_curve(P0, P1, APEX_M, (t + d) / SWING_S, SWING_S) for d in (-h, 0.0, h)]
        np.testing.assert_allclose((at[2].pos - at[0].pos) / (2 * h), at[1].vel, atol=1e-6)
        np.testing.assert_allclose((at[2].vel - at[0].vel) / (2 * h), at[1].acc, atol=1e-4)


def test_bezier_matches_de_casteljau() -> None:
    P = np.random.default_rng(2).normal(size=(5, 3))
    s = 0.3
    pts = P.copy()
    while len(pts) > 1:
        pts = (1 - s) * pts[:-1] + s * pts[1:]
    b, _, _ = bezier(P, s)
    np.testing.assert_allclose(b, pts[0], atol=1e-14)


def test_swing_curve_bad_input() -> None:
    with pytest.raises(ValueError, match="duration_s"):
        swing_curve(P0, P1, APEX_M, 0.5, 0.0)
    with pytest.raises(ValueError, match="apex_height_m"):
        swing_curve(P0, P1, -0.01, 0.5, SWING_S)


@pytest.mark.parametrize("faces", [4, 8])
def test_the_wbc_plans_with_the_mpcs_polygon(model: mujoco.MjModel, faces: int) -> None:
    """Asked for a sideways force of 0.6 f_z on every foot (beyond the pyramid's 0.495 at
    mu 0.7, inside the octagon's 0.647), the WBC's forces stay in its polygon: the pyramid
    cuts them to its face, the octagon passes them (Trap 42), both for both backends."""
    data = _home(model)
    params = WBCParams(mu=0.7, friction_faces=faces, gamma_f=1e6)  # the shipped tracking
    cone = params.cone
    for backend in ("daqp", "piqp"):
        wbc = WholeBodyController(model, params, backend=backend)
        targets = wbc.hold_targets(data)
        f_des = targets.f_des.copy()
        f_des[:, 0] = 0.6 * f_des[:, 2]  # front feet forward, rear feet back: no net force
        f_des[2:, 0] *= -1.0  # and no net moment
        mujoco.mj_step1(model, data)
        out = wbc.step(data, replace(targets, f_des=f_des))
        assert out.status == WBCStatus.SOLVED
        assert cone.slacks(out.f).min() >= -CONE_TOL_N
        ratio = np.abs(out.f[:, 0]) / out.f[:, 2]
        if faces == 4:
            assert ratio.max() <= cone.c + 1e-6 and ratio.max() > cone.c - 1e-3  # on the face
        else:
            assert ratio.min() > 0.55  # beyond the pyramid's 0.495
