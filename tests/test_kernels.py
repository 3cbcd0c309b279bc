"""Every compiled kernel against its numpy form (production's, or an oracle in tests/reference).

:data:`REGISTRY` pairs each kernel of the package with a check: seeded random input, the kernel
and its reference run on it (the MPC build on the default gait's MPC, the contact pass on drops
of the A1 onto a small block scene, each made once), and the largest difference allowed. A
kernel that is not in the registry fails :func:`test_every_kernel_has_a_pair`;
:func:`test_every_kernel_uses_the_source_keyed_cache` checks that each was made by
:func:`robustgait.jit.kernel`.
"""

from __future__ import annotations

import functools
import importlib
import pkgutil
from collections.abc import Callable

import numpy as np
import pytest
from numba.core.registry import CPUDispatcher

import robustgait
from robustgait import jit
from robustgait.assemble import convex_mpc
from robustgait.control import dense_kernels, mpc_kernels, robust_law, swing
from robustgait.control.mpc import ConvexMPC
from robustgait.control.robust_law import RobustLaw
from robustgait.control.wbc import backends, kernels
from robustgait.model import rotations, schedule, srb
from robustgait.model.friction import FrictionCone
from robustgait.model.srb import SRBParams
from robustgait.sim import base_plan, contacts, measure
from robustgait.sim.a1 import load_model
from robustgait.sim.terrain import BlockTerrain
from robustgait.spec import load_spec
from tests.conftest import PAPER_SPEC
from tests.reference import swing as reference_swing
from tests.reference.base_plan import srb_prediction_plan_numpy
from tests.reference.contacts import tumbling_states
from tests.reference.measure import read_state_numpy
from tests.reference.mpc import build_qp_compiled, build_qp_numpy
from tests.reference.rotations import rotation_error_numpy
from tests.reference.solvers import equality_qp_numpy, qp_outputs_numpy

EXACT = 0.0  # the kernel repeats the reference's operations in the same order
ROUNDING = 1e-12  # same formula, different grouping (BLAS products, np vs math trigonometry)
Check = Callable[[np.random.Generator], tuple[object, object]]


def _spd(rng: np.random.Generator, n: int) -> np.ndarray:
    B = rng.standard_normal((n, n))
    return B @ B.T + n * np.eye(n)


def _cholesky(rng):
    A = _spd(rng, 9)
    L = A.copy()
    assert dense_kernels.cholesky_in_place(L, 9)
    return np.tril(L), np.linalg.cholesky(A)


def _cholesky_solve(rng):
    A, y = _spd(rng, 9), rng.standard_normal(9)
    L = np.linalg.cholesky(A)
    out = y.copy()
    dense_kernels.cholesky_solve(L, out)
    return out, np.linalg.solve(A, y)


def _interior(rng):
    n = 12
    H, g = _spd(rng, n), rng.standard_normal(n)
    G, h = rng.standard_normal((8, n)), np.full(8, 1e3)
    L, U = np.zeros((n, n)), np.zeros(n)
    ok = mpc_kernels.interior_solution(H, g, G, h, -np.full(n, 1e3), np.full(n, 1e3), L, U)
    return (ok, U), (True, -np.linalg.solve(H, g))


def _qp_outputs(rng):
    """The paper's pyramid and the octagon, four feet (the rows of the first two decide
    ``first``)."""
    n, got, ref = 12, [], []
    for faces in (4, 8):
        cone = FrictionCone(0.7, faces)
        p = faces * n // 3
        U, lam = rng.uniform(-50, 200, n), rng.standard_normal(n + p) * (rng.random(n + p) < 0.1)
        legs0 = np.array([1, 2], dtype=np.int64)
        act_b, act_r, u0 = np.zeros(n, bool), np.zeros(p, bool), np.zeros(12)
        m, first = mpc_kernels.qp_outputs(
            U, lam, 1e-9, legs0, cone.normals, cone.c, 250.0, act_b, act_r, u0
        )
        got += [act_b, act_r, u0, m, first]
        ref += qp_outputs_numpy(U, lam, 1e-9, legs0, cone, 250.0)
    return tuple(got), tuple(ref)


def _zyx(rng):
    rpy, R = rng.uniform(-np.pi, np.pi, 3), np.empty((3, 3))
    rotations.zyx_matrix_into(rpy[0], rpy[1], rpy[2], R)
    return R, rotations.matrix_from_rpy(rpy)


def _rpy(rng):
    R, out = rotations.matrix_from_rpy(rng.uniform(-1.5, 1.5, 3)), np.empty(3)
    rotations.rpy_from_xmat(R.ravel(), out)
    return out, rotations.rpy_from_matrix(R)


def _rotation_error(rng):
    quat, rpy, out = rng.standard_normal(4), rng.uniform(-1.0, 1.0, 3), np.empty(3)
    quat /= np.linalg.norm(quat)
    rotations.rotation_error(quat, rpy, out)
    return out, rotation_error_numpy(quat, rpy)


def _euler_rates(rng):
    a, w, out = rng.uniform(-1.0, 1.0, 3), rng.standard_normal(3), np.empty(3)
    srb.euler_rates_into(a[0], a[1], w[0], w[1], w[2], out)
    return out, srb.euler_rates(a, w)


def _srb_rk4(rng):
    """The kernel (srb_step_compiled) against the numpy RK4 (srb_step), real and complex."""
    p = _params(rng)
    x, u = rng.standard_normal(12) * 0.3, rng.standard_normal(12) * 30.0
    w, feet = rng.standard_normal(3), rng.standard_normal((4, 3)) * 0.2
    xc = x.astype(complex)
    xc[rng.integers(12)] += 1e-30j
    got = [srb.srb_step_compiled(p, z, u, w, feet, 0.00625, 4) for z in (x, xc)]
    ref = [srb.srb_step(p, z, u, w, feet, 0.00625, 4) for z in (x, xc)]
    return [got[0], got[1].imag * 1e30], [ref[0], ref[1].imag * 1e30]


def _params(rng) -> SRBParams:
    J = np.diag(rng.uniform(0.05, 0.3, 3))
    return SRBParams(12.0, J, np.linalg.inv(J), 9.81, 0.3, rng.uniform(-0.2, 0.2, (4, 2)))


def _raibert(rng):
    p = _params(rng)
    sched = schedule.TrotSchedule(20, 0.02, 0.5, 0.05)
    leg, r, v, psi = 2, rng.standard_normal(2), rng.standard_normal(2), rng.uniform(-3, 3)
    out = np.empty(2)
    schedule.raibert_xy(p.foot_offsets_m[leg], np.cos(psi), np.sin(psi), r[0], r[1], v[0], v[1],
                        0.5 * sched.stance_time_s, 0.05, 0.5, out)  # fmt: skip
    return out, schedule.raibert_foothold(p, sched, leg, r, v, psi)


def _robust_term(rng):
    M, n, m = 6, 16, 5
    contact = np.zeros((M, 4), bool)
    contact[:3, [0, 3]] = contact[3:, [1, 2]] = True
    law = RobustLaw(rng.standard_normal((12, m)), rng.standard_normal((4, m, 10)),
                    rng.standard_normal((M + 1, n)), contact, True, "t", 5.0,
                    rng.standard_normal((10, n)))  # fmt: skip
    z = rng.standard_normal(n)
    return law(4, z, 0.7), law.call_numpy(4, z) * 0.7


def _srb_prediction(rng):
    p, x = _params(rng), rng.standard_normal(12) * 0.3
    r_abs, f_des, feet = rng.standard_normal(3), rng.uniform(0, 60, (4, 3)), rng.random((4, 3))
    contact = np.array([True, False, False, True])
    args = (p, 0.0, 0.02, 1.5, x, r_abs, f_des, feet, contact)
    a, b = base_plan.srb_prediction_plan(*args), srb_prediction_plan_numpy(*args)
    return (a.P0, a.P1, a.P2), (b.P0, b.P1, b.P2)


def _read_state(rng):
    com, qvel, jac = rng.standard_normal(3), rng.standard_normal(18), rng.standard_normal((3, 18))
    xmat = rotations.matrix_from_rpy(rng.uniform(-1, 1, 3)).ravel()
    site_xpos, ref = rng.standard_normal((6, 3)), rng.standard_normal(2)
    sites, legs = np.array([5, 4, 2, 1], dtype=np.int64), np.array([1, 2], dtype=np.int64)
    x, feet, z = np.empty(12), np.empty((4, 3)), np.empty(16)
    measure.read_state(com, xmat, qvel, jac, site_xpos, sites, legs, ref, x, feet, z)
    return (x, feet, z), read_state_numpy(com, xmat, qvel, jac, site_xpos, sites, legs, ref)


def _swing_point(rng):
    p, s, out = rng.standard_normal((2, 3)), rng.uniform(-0.1, 1.1), np.zeros((3, 4, 3))
    swing.swing_point_into(p, s, 0.08, 0.2, out, 2)
    ref = np.empty((3, 3))
    reference_swing.swing_point(p[0].tolist(), p[1].tolist(), 0.08, s, 0.2, ref)
    return out[:, 2], ref


def _base_swing_targets(rng):
    plan, t_s = rng.standard_normal((4, 18)), 1.3
    plan[3, 0] = 1.25
    sw = np.full((4, 8), np.nan)
    sw[1] = (*rng.standard_normal(6), 1.2, 1.4)
    tb, ts, f, st = np.zeros(18), np.zeros((3, 4, 3)), rng.standard_normal((4, 3)), np.ones(4, bool)
    f_out, st_out = np.empty((4, 3)), np.empty(4, bool)
    swing.base_swing_targets(t_s, plan, sw, 0.08, tb, ts, f, f_out, st, st_out)
    tau, ref, T = t_s - 1.25, np.empty((3, 3)), sw[1, 7] - sw[1, 6]
    p0, p1 = sw[1, 0:3].tolist(), sw[1, 3:6].tolist()
    reference_swing.swing_point(p0, p1, 0.08, (t_s - sw[1, 6]) / T, T, ref)
    return (tb, ts[:, 1], f_out), (plan[0] + tau * (plan[1] + tau * plan[2]), ref, f)


def _wbc_case(rng, n_c: int = 2):
    nv, n_s = 18, 4 - n_c
    n_h, n_f = 6 + 3 * n_s, 3 * n_c
    n_eq = n_h + n_f
    st, sw = np.array([0, 3][:n_c] + [1, 2][: n_c - 2], dtype=np.int64), np.array([1, 2][:n_s])
    idx = np.concatenate([(3 * np.concatenate([sw, st])[:, None] + np.arange(3)).ravel(), st, sw,
                          [n_c]]).astype(np.int64)  # fmt: skip
    return nv, n_h, n_f, n_eq, idx


def _output_rows(rng):
    nv, n_h, n_f, n_eq, idx = _wbc_case(rng)
    jac, qvel = rng.standard_normal((2, 12, nv)), rng.standard_normal(nv)
    J, vec = np.zeros((n_eq, nv)), np.zeros((4, n_eq))
    tb, ts, base, pts = rng.standard_normal(18), rng.standard_normal((3, 4, 3)), \
        rng.standard_normal(3), rng.standard_normal((4, 3))  # fmt: skip
    quat = rng.standard_normal(4)
    quat /= np.linalg.norm(quat)
    xmat = np.empty(9)
    rotations.zyx_matrix_into(*rng.uniform(-1, 1, 3), xmat.reshape(3, 3))
    kernels.output_rows(jac, qvel, idx, J, vec, tb, ts, base, quat, xmat, pts)
    rows = idx[:12]
    swing_legs = idx[12 + idx[16] : 16]
    h = np.concatenate([tb[0:3] - base, -rotation_error_numpy(quat, tb[9:12]),
                        (ts[0, swing_legs] - pts[swing_legs]).ravel()])  # fmt: skip
    ref = (jac[0][rows], (jac[1] @ qvel)[rows], xmat.reshape(3, 3), h,
           np.concatenate([tb[3:6], tb[12:15], ts[1, swing_legs].ravel()]),
           np.concatenate([tb[6:9], tb[15:18], ts[2, swing_legs].ravel()]))  # fmt: skip
    got = (J[6:], vec[0, 6:], J[3:6, 3:6], vec[1, :n_h], vec[2, :n_h], vec[3, :n_h])
    return got, ref


def _assemble_qp(rng):
    nv, n_h, n_f, n_eq, idx = _wbc_case(rng)
    nj, n = nv - 6, nv - 6 + n_f + n_h
    J, X = rng.standard_normal((n_eq, nv)), rng.standard_normal((n_eq, nv))
    bias, passive, qvel = rng.standard_normal(nv), rng.standard_normal(nv), rng.standard_normal(nv)
    vec, grav, f_des = rng.standard_normal((4, n_eq)), np.array([0, 0, -9.81]), \
        rng.standard_normal((4, 3))  # fmt: skip
    prm = np.array([400.0, 40.0, 1e4, 1.0])
    F, A, b, g = np.empty(nv), np.zeros((n_eq + 8, n)), np.empty(n_eq), np.zeros(n)
    v = vec.copy()
    kernels.assemble_qp(J, X, bias, passive, F, qvel, v, grav, prm, idx, A, b, g, f_des)
    XF = X @ (bias - passive)
    jdq = vec[0].copy()
    jdq[0:3] = grav + XF[0:3]
    b_ref = XF - jdq
    b_ref[:n_h] += vec[3, :n_h] + 400.0 * vec[1, :n_h] + 40.0 * (vec[2, :n_h] - J[:n_h] @ qvel)
    g_ref = np.zeros(n)
    g_ref[nj : nj + n_f] = -1e4 * f_des[idx[12:14]].ravel()
    ref = (bias - passive, X[:, 6:], X @ J[n_h:].T, b_ref, g_ref)
    return (F, A[:n_eq, :nj], A[:n_eq, nj : nj + n_f], b, g), ref


def _solution_parts(rng):
    _, _, n_f, _, idx = _wbc_case(rng)
    x, tau, f = rng.standard_normal(12 + n_f + 12), np.empty(12), np.empty((4, 3))
    norm = kernels.solution_parts(x, idx, tau, f)
    f_ref = np.zeros((4, 3))
    f_ref[idx[12:14]] = x[12 : 12 + n_f].reshape(2, 3)
    return (norm, tau, f), (np.linalg.norm(x[12 + n_f :]), x[:12], f_ref)


def _kkt_solve(rng):
    n, n_eq = 20, 8
    Hd, g = rng.uniform(1, 10, n), rng.standard_normal(n)
    A, b = np.vstack([rng.standard_normal((n_eq, n)), np.zeros((2, n))]), rng.standard_normal(n_eq)
    x, lam = np.empty(n), np.empty(n_eq + 2)
    ws = np.zeros(n + 2, dtype=np.int8)
    tol = np.array([1e-9, 1e-9, 1e-9])
    code = backends.kkt_solve(Hd, g, A, b, np.full(n, -1e6), np.full(n, 1e6), n_eq, ws, tol, x, lam)
    x_ref, lam_ref = equality_qp_numpy(Hd, g, A[:n_eq], b)
    return (code, x, lam[:n_eq]), (backends.KKT_OK, x_ref, lam_ref)


@functools.cache
def _mpc(position_reference: str) -> ConvexMPC:
    """The default gait's MPC, made once per position reference."""
    spec = load_spec(PAPER_SPEC, overrides=[f"mpc.position_reference={position_reference}"])
    return convex_mpc(spec)


def _build_qp(rng):
    got, ref = [], []
    for mpc in (_mpc("absolute"), _mpc("reanchored")):
        for v in (None, 10.0 * rng.standard_normal(12)):
            k = int(rng.integers(2 * mpc.sched.M))
            x, st = rng.standard_normal(12) * 0.3, rng.uniform(-0.3, 0.3, (2, 2))
            x[2], x[8] = rng.uniform(0.2, 0.35), rng.uniform(-np.pi, np.pi)
            got.append(build_qp_compiled(mpc, k, x, st, v))
            ref.append(build_qp_numpy(mpc, k, x, st, v))
    return got, ref


@functools.cache
def _contact_scene() -> measure.SRBMeasure:
    """A 1 m strip of blocks on the floor, made once: feet, calves on blocks, trunk and hips."""
    model = load_model(terrain=BlockTerrain(1.0, start_x_m=0.4, block_height_m=0.08, seed=3))
    return measure.SRBMeasure(model)


def _scan_contacts(rng):
    meas, f, got, ref = _contact_scene(), np.zeros((4, 3)), [], []
    assert meas.compiled_contacts
    seed = int(rng.integers(2**31))
    for data in tumbling_states(meas.model, seed, n_drops=8, steps=30, x_m=(0.2, 1.6)):
        for blocks_fail in (False, True):
            meas.blocks_fail = blocks_fail
            got.append((*meas.scan_contacts(data, f), *f.ravel()))
            ref.append((*meas.ground_touches(data), *meas.foot_forces(data, f).ravel()))
    # a row a state: (robot geom, world geom, stumbles, the 4 x 3 foot forces); the states must
    # hold falls, calves on blocks (stumbles) and loaded feet
    got, ref = np.array(got), np.array(ref)
    assert (ref[:, 0] >= 0).any() and (ref[:, 2] > 0).any() and (ref[:, 5::3] > 1).any()
    return (got[:, :3], got[:, 3:]), (ref[:, :3], ref[:, 3:])


REGISTRY: dict[object, tuple[Check, float]] = {
    dense_kernels.cholesky_in_place: (_cholesky, ROUNDING),
    dense_kernels.cholesky_solve: (_cholesky_solve, ROUNDING),
    mpc_kernels.interior_solution: (_interior, ROUNDING),
    mpc_kernels.qp_outputs: (_qp_outputs, EXACT),
    mpc_kernels.build_qp: (_build_qp, ROUNDING),
    rotations.zyx_matrix_into: (_zyx, EXACT),
    rotations.rpy_from_xmat: (_rpy, EXACT),
    rotations.rotation_error: (_rotation_error, ROUNDING),
    srb.euler_rates_into: (_euler_rates, ROUNDING),
    srb.srb_rk4: (_srb_rk4, ROUNDING),
    srb._rhs_into: (_srb_rk4, ROUNDING),
    schedule.raibert_xy: (_raibert, ROUNDING),
    robust_law.robust_term: (_robust_term, ROUNDING),
    base_plan.srb_prediction: (_srb_prediction, ROUNDING),
    measure.read_state: (_read_state, ROUNDING),
    swing.swing_point_into: (_swing_point, EXACT),
    swing.base_swing_targets: (_base_swing_targets, EXACT),
    kernels.output_rows: (_output_rows, ROUNDING),
    kernels.assemble_qp: (_assemble_qp, 1e-10),
    kernels.solution_parts: (_solution_parts, ROUNDING),
    backends.kkt_solve: (_kkt_solve, 1e-9),
    contacts.scan_contacts: (_scan_contacts, ROUNDING),
}


def _flat(value: object) -> list[np.ndarray]:
    if isinstance(value, tuple | list):
        return [a for v in value for a in _flat(v)]
    return [np.asarray(value, dtype=float)]


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("kern", list(REGISTRY), ids=lambda k: k.__name__)
def test_kernel_matches_its_reference(kern: object, seed: int) -> None:
    check, tol = REGISTRY[kern]
    got, ref = check(np.random.default_rng(seed))
    got, ref = _flat(got), _flat(ref)
    assert len(got) == len(ref)
    for a, b in zip(got, ref, strict=True):
        scale = max(1.0, float(np.max(np.abs(b), initial=0.0)))
        np.testing.assert_allclose(a, b, rtol=0, atol=tol * scale)


def _dispatchers() -> dict[str, CPUDispatcher]:
    found = {}
    for info in pkgutil.walk_packages(robustgait.__path__, "robustgait."):
        if info.name.endswith("__main__"):
            continue
        module = importlib.import_module(info.name)
        for name, obj in vars(module).items():
            if isinstance(obj, CPUDispatcher) and obj.py_func.__module__ == info.name:
                found[f"{info.name}.{name}"] = obj
    return found


def test_every_kernel_has_a_pair() -> None:
    found = _dispatchers()
    missing = sorted(name for name, d in found.items() if d not in REGISTRY)
    assert not missing, f"kernels without a (kernel, reference) pair in REGISTRY: {missing}"
    assert len(found) >= len(REGISTRY)


def test_every_kernel_uses_the_source_keyed_cache() -> None:
    for name, d in _dispatchers().items():
        assert d._cache._cache_path.startswith(jit.CACHE_DIR), name
