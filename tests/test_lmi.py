"""Tests of robustgait.analysis.lmi (Theorem 3, eq. 19-20, with the D term).

The test system is a planar single rigid body (x, z, pitch and their rates; two legs with
(fx, fz) each; a force disturbance on the COM) in physical units (dt = 6.25 ms, 12.45 kg), closed
by a stiff LQR that stands in for the MPC, and written in mixed coordinates (a similarity of
condition number ~10, as the Floquet transform does). Its vertices are stance patterns: both
legs, front only, rear only (swing legs give zero columns of B), and moved feet.
"""

from __future__ import annotations

import warnings

import cvxpy as cp
import numpy as np
import pytest
from scipy.linalg import solve_discrete_are, solve_discrete_lyapunov

from robustgait.analysis import certify as ce
from robustgait.analysis import lmi
from robustgait.analysis.lmi import LMIError, Vertex, synthesize
from robustgait.analysis.lmi.blocks import block_hinf, blocks_h2, sym

DT, MASS, INERTIA = 6.25e-3, 12.45, 0.3
W_V = 1e-3 * np.eye(4)  # 1 mm of position error weighs as much as 1 N of feedback force
W_SCALE = np.array([10.0, 10.0])  # N

#: mu against the exact single-vertex optimum (DARE / H-infinity Riccati). The LMIs are solved
#: with margin eps = 1e-5 on blocks of a scaled problem whose optimum is ~1 and certified at
#: 1e-7; the margin acts like a process noise of that size amplified by the closed-loop Gramian
#: (1 / (1 - rho^2) ~ 20), i.e. 1e-5..1e-4. Measured: 9e-6..1.3e-5 (H2), 3e-6..5e-6 (H-infinity).
MU_RTOL = 1e-4
#: The a-posteriori norm of the returned gain against the optimum: the gain itself is not
#: perturbed by the margin at first order. Measured: 1e-9..8e-9 (H2), 4e-8..5e-8 (H-infinity).
GAIN_RTOL = 1e-6
#: Bisection for the state-feedback H-infinity optimum: 60 halvings of a bracket of relative
#: width ~1 leave ~1e-18; the Riccati tests themselves decide to ~1e-12.
BISECT_RTOL = 1e-10
#: Two solves of the same problem (active set against all vertices, or in other units): both are
#: within MU_RTOL of the common optimum, so they agree to twice that.
SAME_PROBLEM_RTOL = 2 * MU_RTOL


def _b_matrix(contact, feet) -> np.ndarray:
    B = np.zeros((6, 4))
    for j, (c, (px, pz)) in enumerate(zip(contact, feet, strict=True)):
        if c:
            B[3, 2 * j] = B[4, 2 * j + 1] = DT / MASS
            B[5, 2 * j] = -pz * DT / INERTIA  # pitch torque = px fz - pz fx
            B[5, 2 * j + 1] = px * DT / INERTIA
    return B


@pytest.fixture(scope="module")
def planar() -> tuple[np.ndarray, list[Vertex]]:
    rng = np.random.default_rng(0)
    A = np.eye(6)
    A[0:3, 3:6] = DT * np.eye(3)
    feet = [(0.18, -0.3), (-0.18, -0.3)]
    E = np.zeros((6, 2))
    E[3, 0] = E[4, 1] = DT / MASS
    C = np.zeros((2, 6))
    C[0, 0] = C[1, 1] = 1.0
    B2 = _b_matrix((1, 1), feet)
    Q = np.diag([3e5, 3e6, 1e5, 1e4, 1e4, 5e3]) * DT
    R = np.eye(4) * DT
    P = solve_discrete_are(A, B2, Q, R)
    A_cl = A - B2 @ np.linalg.solve(R + B2.T @ P @ B2, B2.T @ P @ A)
    S = np.eye(6) + 0.3 * rng.standard_normal((6, 6))
    Si = np.linalg.inv(S)
    patterns = [
        ((1, 1), feet),
        ((1, 0), feet),
        ((0, 1), feet),
        ((1, 1), [(0.22, -0.28), (-0.14, -0.31)]),
        ((1, 0), [(0.24, -0.29), (-0.18, -0.3)]),
        ((0, 1), [(0.18, -0.3), (-0.12, -0.32)]),
    ]
    verts = [Vertex(Si @ _b_matrix(c, f), Si @ E, C @ S) for c, f in patterns]
    return Si @ A_cl @ S, verts


# ----------------------------------------------------------------------------- references


def _h2_dare(A, v: Vertex, W_v, w) -> tuple[float, np.ndarray]:
    """Optimal state-feedback H2^2: LQR with Q = C^T C, R = W_v^T W_v; cost trace(E^T P E)."""
    Ew = v.E_bar * w
    R = W_v.T @ W_v
    P = solve_discrete_are(A, v.B_bar, v.C_bar.T @ v.C_bar, R)
    K = -np.linalg.solve(R + v.B_bar.T @ P @ v.B_bar, v.B_bar.T @ P @ A)
    return float(np.trace(Ew.T @ P @ Ew)), K


def _hinf_riccati_ok(A, v: Vertex, W_v, w, g2: float) -> bool:
    """Is there a static state feedback with ||T||_inf^2 < g2? (Basar and Bernhard, CLPS game).

    Yes iff the indefinite DARE with B = [B, E], R = diag(W_v^T W_v, -g2 I), Q = C^T C has a
    stabilising solution X >= 0 with g2 I - E^T X E > 0 (the disturbance cannot see v).
    """
    Ew = v.E_bar * w
    nu, nw = v.B_bar.shape[1], Ew.shape[1]
    Bg = np.hstack([v.B_bar, Ew])
    Rg = np.block([[W_v.T @ W_v, np.zeros((nu, nw))], [np.zeros((nw, nu)), -g2 * np.eye(nw)]])
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            X = solve_discrete_are(A, Bg, v.C_bar.T @ v.C_bar, Rg)
    except (np.linalg.LinAlgError, ValueError):
        return False
    if not np.all(np.isfinite(X)):
        return False
    X = 0.5 * (X + X.T)
    if np.linalg.eigvalsh(X)[0] < -1e-9 * np.linalg.norm(X):
        return False
    if np.linalg.eigvalsh(g2 * np.eye(nw) - Ew.T @ X @ Ew)[0] <= 0:
        return False
    F = np.linalg.solve(Rg + Bg.T @ X @ Bg, Bg.T @ X @ A)
    return bool(np.max(np.abs(np.linalg.eigvals(A - Bg @ F))) < 1)


def _hinf_optimum(A, v: Vertex, W_v, w, upper: float) -> float:
    """Bisection for the state-feedback H-infinity optimum (squared) below a feasible ``upper``."""
    assert _hinf_riccati_ok(A, v, W_v, w, upper * (1 + 1e-9))
    lo, hi = 0.0, upper * (1 + 1e-9)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if _hinf_riccati_ok(A, v, W_v, w, mid) else (mid, hi)
    return hi


def _solved(res) -> bool:
    """Converged and certified. On polytopes Clarabel sometimes ends 'AlmostSolved' (cvxpy:
    'optimal_inaccurate') at the same mu; the bound is certified independently of that word."""
    return res.status in ("optimal", "optimal_inaccurate") and res.scaling["certified"]


def _norm(norm, A, v, K, W_v=W_V, w=W_SCALE) -> float:
    fn = ce.h2_norm_sq if norm == "h2" else ce.hinf_norm_sq
    return fn(*ce.closed_loop(A, v, K, W_v, w))


# ----------------------------------------------------------------------------- single vertex


@pytest.mark.parametrize("i", [0, 1])
def test_h2_single_vertex_equals_dare_optimum(planar, i: int) -> None:
    """With one vertex (19) is exact: mu -> the LQR cost trace(E^T P E), K -> the LQR gain."""
    A, verts = planar
    v = verts[i]  # i = 1: the rear leg swings (two zero columns of B)
    J, K_lqr = _h2_dare(A, v, W_V, W_SCALE)
    res = synthesize("h2", A, [v], W_V, W_SCALE)
    assert res.status == "optimal"
    assert res.lmi_min_eig > 0
    post = _norm("h2", A, v, res.K)
    assert post < res.mu  # the certificate
    assert post >= J * (1 - GAIN_RTOL)  # no gain beats the DARE
    assert post == pytest.approx(J, rel=GAIN_RTOL)
    assert res.mu == pytest.approx(J, rel=MU_RTOL)
    np.testing.assert_allclose(res.K, K_lqr, rtol=0, atol=1e-2 * np.abs(K_lqr).max())


def test_hinf_single_vertex_equals_riccati_optimum(planar) -> None:
    A, verts = planar
    v = verts[0]
    _, K_lqr = _h2_dare(A, v, W_V, W_SCALE)
    hinf_lqr = _norm("hinf", A, v, K_lqr)
    g2 = _hinf_optimum(A, v, W_V, W_SCALE, hinf_lqr)
    res = synthesize("hinf", A, [v], W_V, W_SCALE)
    assert res.status == "optimal"
    assert res.lmi_min_eig > 0
    post = _norm("hinf", A, v, res.K)
    assert post < res.mu  # the certificate
    assert post >= g2 * (1 - BISECT_RTOL - GAIN_RTOL)  # no static gain beats gamma*
    assert post == pytest.approx(g2, rel=GAIN_RTOL)
    assert res.mu == pytest.approx(g2, rel=MU_RTOL)
    assert res.mu < hinf_lqr  # the LQR gain is a feasible, worse point (here by ~37 %)


# ----------------------------------------------------------------------------- polytope


@pytest.mark.parametrize("norm", ["h2", "hinf"])
def test_polytope_certificate_holds_everywhere(planar, norm: str) -> None:
    A, verts = planar
    verts = verts[:4]
    res = synthesize(norm, A, verts, W_V, W_SCALE)
    assert _solved(res)
    assert res.lmi_min_eig > 0
    vn = ce.vertex_norms_sq(norm, A, verts, res.K, W_V, W_SCALE)
    assert np.all(vn < res.mu)
    # (21): the bound holds on the whole polytope, not only at the vertices
    rng = np.random.default_rng(5)
    for theta in rng.dirichlet(np.ones(len(verts)), size=5):
        mix = Vertex(
            *(
                sum(t * np.asarray(getattr(v, f)) for t, v in zip(theta, verts, strict=True))
                for f in ("B_bar", "E_bar", "C_bar")
            )
        )
        assert _norm(norm, A, mix, res.K) < res.mu
    # robust mu is at least every vertex's own optimum
    singles = []
    for v in verts:
        J, K_lqr = _h2_dare(A, v, W_V, W_SCALE)
        singles.append(
            J if norm == "h2" else _hinf_optimum(A, v, W_V, W_SCALE, _norm("hinf", A, v, K_lqr))
        )
    assert res.mu >= max(singles)
    assert res.mu > 1.01 * max(singles)  # and here really more: no gain is optimal for all
    np.testing.assert_allclose(res.scaling["vertex_mu"].max(), res.mu, rtol=1e-12)


@pytest.mark.parametrize("norm", ["h2", "hinf"])
def test_active_set_reaches_the_all_vertex_optimum(planar, norm: str) -> None:
    A, verts = planar  # 6 vertices: the active set is used
    full = synthesize(norm, A, verts, W_V, W_SCALE, active_set=False)
    act = synthesize(norm, A, verts, W_V, W_SCALE)
    assert _solved(full) and _solved(act)
    assert act.mu == pytest.approx(full.mu, rel=SAME_PROBLEM_RTOL)
    assert act.lmi_min_eig > 0 and full.lmi_min_eig > 0
    vn = ce.vertex_norms_sq(norm, A, verts, act.K, W_V, W_SCALE)
    assert np.all(vn < act.mu)


def test_result_does_not_depend_on_units(planar) -> None:
    """Same system in other units (from mm to km, kN) after a mixing: same mu, K transformed.

    ``x = T0 x'`` with ``T0 = M diag(units)``: the units change outermost, as when the Floquet
    basis of physical states is expressed in other units. (Mixing quantities whose sizes differ
    by 1e6 *after* the unit change is not a unit change: it makes the data themselves lose those
    digits.)
    """
    A, verts = planar
    v = verts[0]
    rng = np.random.default_rng(9)
    M = np.eye(6) + 0.2 * rng.standard_normal((6, 6))
    T0 = M @ np.diag([1e-3, 1e2, 1.0, 1e3, 1e-2, 10.0])
    T0i = np.linalg.inv(T0)
    v2 = Vertex(T0i @ v.B_bar * 1e3, T0i @ v.E_bar, v.C_bar @ T0)  # inputs in kN
    W2 = W_V * 1e3
    r1 = synthesize("h2", A, [v], W_V, W_SCALE)
    r2 = synthesize("h2", T0i @ A @ T0, [v2], W2, W_SCALE)
    assert r2.status == "optimal"
    assert r2.mu == pytest.approx(r1.mu, rel=SAME_PROBLEM_RTOL)
    K1_in_2 = (r1.K @ T0) / 1e3
    np.testing.assert_allclose(r2.K, K1_in_2, rtol=0, atol=1e-2 * np.abs(K1_in_2).max())


# ----------------------------------------------------------------------------- traps and failures


def test_cheap_control_warns(planar) -> None:
    """W_v = 0 (the paper's LMIs as written, z = position only): a deadbeat-like gain."""
    A, verts = planar
    with pytest.warns(UserWarning, match="trap 5"):
        res = synthesize("h2", A, verts[:2], np.zeros((4, 4)), W_SCALE)
    assert res.scaling["K_scaled_norm"] > lmi.CHEAP_CONTROL_GAIN
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a real penalty on v does not warn
        ok = synthesize("h2", A, verts[:2], W_V, W_SCALE)
    assert ok.scaling["K_scaled_norm"] < lmi.CHEAP_CONTROL_GAIN
    assert res.mu < 1e-2 * ok.mu  # cheap: almost no position error is left


@pytest.mark.parametrize("norm", ["h2", "hinf"])
def test_unstabilizable_returns_non_optimal_status(norm: str) -> None:
    A = np.diag([1.2, 0.5])  # unstable mode, no input: nothing can stabilise it
    v = Vertex(np.zeros((2, 1)), np.array([[1.0], [1.0]]), np.array([[1.0, 0.0]]))
    res = synthesize(norm, A, [v], np.eye(1), np.ones(1))
    assert res.status != "optimal"
    assert "infeasible" in res.status
    assert res.mu == np.inf and np.all(np.isnan(res.K))


def test_malformed_input_raises(planar) -> None:
    A, verts = planar
    with pytest.raises(LMIError):
        synthesize("h3", A, verts, W_V, W_SCALE)  # type: ignore[arg-type]
    with pytest.raises(LMIError):
        synthesize("h2", A[:5, :5], verts, W_V, W_SCALE)
    with pytest.raises(LMIError):
        synthesize("h2", A, verts, W_V[:, :3], W_SCALE)
    with pytest.raises(LMIError):
        synthesize("h2", A, verts, W_V, -W_SCALE)
    with pytest.raises(LMIError):
        synthesize("h2", A, [], W_V, W_SCALE)


# ----------------------------------------------------------------------------- vertex certificate


@pytest.mark.parametrize("norm", ["h2", "hinf"])
def test_vertex_bound_matches_an_sdp(norm: str) -> None:
    """The doubling-based vertex certificate equals the SDP over P (and W) for fixed X, L."""
    rng = np.random.default_rng(4)
    m, nu, nw, nz, eps = 5, 2, 2, 2, 1e-6
    checked = 0
    for _ in range(8):
        A = rng.standard_normal((m, m))
        A *= 0.9 / np.max(np.abs(np.linalg.eigvals(A)))
        B = rng.standard_normal((m, nu))
        E = rng.standard_normal((m, nw))
        C = rng.standard_normal((nz, m))
        D = 0.3 * rng.standard_normal((nu, nu))
        K = 0.1 * rng.standard_normal((nu, m))
        Acl = A + B @ K
        if np.max(np.abs(np.linalg.eigvals(Acl))) >= 0.98:
            continue
        G = solve_discrete_lyapunov(Acl, E @ E.T)
        g = np.linalg.norm(G)
        X = 1.3 * G + 0.2 * g * np.eye(m) + 0.01 * g * rng.standard_normal((m, m))
        L = K @ X
        mu_l, P_l, _ = lmi.vertex_bound(norm, A, B, E, C, D, X, L, eps)
        P = cp.Variable((m, m), symmetric=True)
        if norm == "h2":
            W = cp.Variable((nz + nu, nz + nu), symmetric=True)
            M1, M2 = blocks_h2(A, B, E, C, D, X, L, P, W, reduced=True)
            cons = [sym(M1) >> eps * np.eye(M1.shape[0]), sym(M2) >> eps * np.eye(2 * m)]
            prob = cp.Problem(cp.Minimize(cp.trace(W) + eps), cons)
        else:
            mu = cp.Variable()
            M = block_hinf(A, B, E, C, D, X, L, P, mu, reduced=True)
            prob = cp.Problem(cp.Minimize(mu), [sym(M) >> eps * np.eye(M.shape[0])])
        try:
            prob.solve(solver="CLARABEL")
        except cp.SolverError:
            continue
        if prob.status == "infeasible":
            assert mu_l == np.inf
            continue
        if prob.status != "optimal":  # an inaccurate SDP cannot referee
            continue
        assert mu_l == pytest.approx(prob.value, rel=1e-5)
        checked += 1
    assert checked >= 3


@pytest.mark.parametrize("norm", ["h2", "hinf"])
def test_the_active_set_leaves_dominated_vertices_out(planar, norm: str) -> None:
    """Nine of twelve vertices are copies of three with the disturbance input scaled by
    c < 1: for any gain their norm is c times the original's, so the optimum is the three
    originals' and the active set certifies most copies without solving for them.

    (Whether the active set pays off on a general polytope depends on the solver's path: on
    the 6-vertex ``planar`` set it ends with all six, or with three, by package versions.)
    """
    A, verts = planar
    originals = verts[0:3]
    copies = [Vertex(v.B_bar, c * np.asarray(v.E_bar), v.C_bar) for c in (0.3, 0.5, 0.7)
              for v in originals]  # fmt: skip
    three = synthesize(norm, A, originals, W_V, W_SCALE)
    act = synthesize(norm, A, originals + copies, W_V, W_SCALE)
    assert _solved(three) and _solved(act)
    assert act.mu == pytest.approx(three.mu, rel=SAME_PROBLEM_RTOL)
    assert act.scaling["rounds"] >= 2
    assert len(act.scaling["active_vertices"]) <= 6  # half of the twelve, at most
    vn = ce.vertex_norms_sq(norm, A, originals + copies, act.K, W_V, W_SCALE)
    assert np.all(vn < act.mu)


def test_the_synth_stage_solves_both_norms_at_once_as_one_after_the_other(planar) -> None:
    """synth solves the H2 and H-infinity LMIs in two threads (the SDP solver releases the GIL):
    the same gains bit for bit as one solve after the other, and a warning raised inside a
    thread (W_v = 0, trap 5) still reaches the stage's progress, once."""
    from types import SimpleNamespace

    from robustgait.stages.synth import NORMS, _first_solves

    A, verts = planar
    spec = SimpleNamespace(synth=SimpleNamespace(solver="CLARABEL"))
    lines: list[str] = []
    at_once = _first_solves(spec, A, verts[:2], W_V, W_SCALE, lines.append)
    for norm in NORMS:
        alone = synthesize(norm, A, verts[:2], W_V, W_SCALE)
        np.testing.assert_array_equal(at_once[norm].K, alone.K)
        assert at_once[norm].mu == alone.mu
    assert not lines
    cheap = _first_solves(spec, A, verts[:2], np.zeros((4, 4)), W_SCALE, lines.append)
    assert sum("h2 synthesis with W_v = 0" in ln for ln in lines) == 1, lines
    assert cheap["h2"].scaling["K_scaled_norm"] > lmi.CHEAP_CONTROL_GAIN
