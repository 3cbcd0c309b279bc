"""Tests of robustgait.analysis.certify: norms, closed loops, periodic spectral radius."""

from __future__ import annotations

import numpy as np
import pytest

from robustgait.analysis import certify as ce
from robustgait.analysis.lmi import Vertex

#: Lyapunov solve against a closed form or a long impulse sum: both are exact up to rounding.
LYAP_RTOL = 1e-10
#: Grid plus bounded refinement locates a smooth maximum to ~1e-12 in frequency, so the peak
#: value is exact to rounding; 1e-9 leaves room for the conditioning of a sharp resonance.
HINF_RTOL = 1e-9
#: Spectral radius of a 5-factor product of well-conditioned matrices.
RHO_RTOL = 1e-10


def _random_stable(rng: np.random.Generator, n: int, rho: float) -> np.ndarray:
    A = rng.standard_normal((n, n))
    return A * (rho / np.max(np.abs(np.linalg.eigvals(A))))


# ----------------------------------------------------------------------------- H2


def test_h2_scalar_closed_form() -> None:
    a, e, c = 0.7, 2.0, 1.5
    expected = c**2 * e**2 / (1 - a**2)
    got = ce.h2_norm_sq(np.array([[a]]), np.array([[e]]), np.array([[c]]))
    assert got == pytest.approx(expected, rel=LYAP_RTOL)


def test_h2_matches_truncated_impulse_response() -> None:
    rng = np.random.default_rng(1)
    n, nw, nz = 6, 2, 3
    A = _random_stable(rng, n, 0.9)
    E = rng.standard_normal((n, nw))
    C = rng.standard_normal((nz, n))
    total, Ak = 0.0, np.eye(n)
    for _ in range(600):  # 0.9^600 ~ 1e-28: the tail is below rounding
        total += float(np.sum((C @ Ak @ E) ** 2))
        Ak = A @ Ak
    assert ce.h2_norm_sq(A, E, C) == pytest.approx(total, rel=LYAP_RTOL)
    D = rng.standard_normal((nz, nw))
    assert ce.h2_norm_sq(A, E, C, D) == pytest.approx(total + np.sum(D**2), rel=LYAP_RTOL)


def test_h2_and_hinf_are_inf_when_unstable() -> None:
    A = np.diag([1.01, 0.5])
    E = np.ones((2, 1))
    C = np.ones((1, 2))
    assert ce.h2_norm_sq(A, E, C) == np.inf
    assert ce.hinf_norm_sq(A, E, C) == np.inf
    assert ce.h2_norm_sq(np.diag([1.0, 0.5]), E, C) == np.inf  # marginal counts as unstable


# ----------------------------------------------------------------------------- H-infinity


@pytest.mark.parametrize("a", [0.6, -0.6])
def test_hinf_scalar_closed_form(a: float) -> None:
    """|c e / (e^{jw} - a)|^2 peaks at w = 0 for a > 0 and at w = pi for a < 0."""
    e, c = 2.0, 1.5
    expected = (c * e / (1 - abs(a))) ** 2
    got = ce.hinf_norm_sq(np.array([[a]]), np.array([[e]]), np.array([[c]]))
    assert got == pytest.approx(expected, rel=HINF_RTOL)


@pytest.mark.parametrize("n_grid", [16, 1024])
def test_hinf_lightly_damped_peak_off_zero(n_grid: int) -> None:
    """T(z) = 1 / ((z - p)(z - conj p)), p = r e^{j theta}.

    With c = cos w, |den|^2 = 4 r^2 c^2 - 4 r (1 + r^2) cos(theta) c + (1 + r^2)^2
    - 4 r^2 sin^2(theta), minimal at c* = (1 + r^2) cos(theta) / (2 r) (here < 1, so the peak is
    at w* = arccos(c*) ~ theta, not at 0) with value sin^2(theta) (1 - r^2)^2.
    """
    r, theta = 0.99, 0.5
    A = np.array([[0.0, 1.0], [-(r**2), 2 * r * np.cos(theta)]])
    E = np.array([[0.0], [1.0]])
    C = np.array([[1.0, 0.0]])
    c_star = (1 + r**2) * np.cos(theta) / (2 * r)
    assert c_star < 1.0
    expected = 1.0 / (np.sin(theta) ** 2 * (1 - r**2) ** 2)
    got = ce.hinf_norm_sq(A, E, C, n_grid=n_grid)
    assert got == pytest.approx(expected, rel=HINF_RTOL)
    # the DC gain is much smaller: the peak really is off w = 0
    dc = float((C @ np.linalg.solve(np.eye(2) - A, E))[0, 0] ** 2)
    assert dc < 1e-2 * expected


def test_hinf_bounds_h2_per_channel() -> None:
    """Parseval: ||T||_2^2 <= nw ||T||_inf^2 and ||T||_inf^2 >= sigma_max(T(1))^2."""
    rng = np.random.default_rng(7)
    A = _random_stable(rng, 5, 0.95)
    E = rng.standard_normal((5, 2))
    C = rng.standard_normal((3, 5))
    h2, hinf = ce.h2_norm_sq(A, E, C), ce.hinf_norm_sq(A, E, C)
    assert h2 <= 2 * hinf
    T1 = C @ np.linalg.solve(np.eye(5) - A, E)
    assert hinf >= np.linalg.svd(T1, compute_uv=False)[0] ** 2 * (1 - HINF_RTOL)


# ----------------------------------------------------------------------------- closed loops


def test_closed_loop_and_vertex_norms() -> None:
    rng = np.random.default_rng(3)
    m, nu, nw, nz = 4, 2, 1, 2
    A = _random_stable(rng, m, 0.8)
    v = Vertex(
        rng.standard_normal((m, nu)), rng.standard_normal((m, nw)), rng.standard_normal((nz, m))
    )
    K = 0.05 * rng.standard_normal((nu, m))
    W_v = np.diag([0.3, 0.7])
    w = np.array([2.0])
    A_cl, E_cl, C_cl = ce.closed_loop(A, v, K, W_v, w)
    np.testing.assert_allclose(A_cl, A + v.B_bar @ K)
    np.testing.assert_allclose(E_cl, v.E_bar * 2.0)
    np.testing.assert_allclose(C_cl, np.vstack([v.C_bar, W_v @ K]))
    # the D term adds sum_k ||W_v K x_k||^2 to the output energy
    h2 = ce.vertex_norms_sq("h2", A, [v, (v.B_bar, v.E_bar, v.C_bar)], K, W_v, w)
    assert h2.shape == (2,) and h2[0] == h2[1]
    no_d = ce.vertex_norms_sq("h2", A, [v], K, np.zeros((2, 2)), w)[0]
    assert h2[0] > no_d
    with pytest.raises(ValueError):
        ce.vertex_norms_sq("h3", A, [v], K, W_v, w)  # type: ignore[arg-type]


def test_stagewise_norms_inf_where_frozen_loop_unstable() -> None:
    A = np.diag([0.5, 0.9])
    B = np.stack([np.array([[0.0], [0.0]]), np.array([[0.0], [1.0]])])
    E = np.stack([np.eye(2)[:, :1]] * 2)
    C = np.stack([np.eye(2)[:1]] * 2)
    K = np.array([[0.0, 0.5]])  # stage 1: 0.9 + 0.5 = 1.4 -> unstable
    sn = ce.stagewise_norms_sq("h2", A, B, E, C, K, np.zeros((1, 1)), np.ones(1))
    assert np.isfinite(sn[0]) and sn[1] == np.inf
    assert sn[0] == pytest.approx(1 / (1 - 0.25), rel=LYAP_RTOL)


# ----------------------------------------------------------------------------- periodic system


def _periodic_system(rng, M=5, n=3, m=2, nu=2):
    """A_k, B_k, Lambda_inv_k, K with prescribed closed-loop factors F_k and known product.

    F_k = S_{k+1} D_k S_k^-1 with S_0 = S_M = I telescopes: prod F_k = prod D_k (diagonal).
    A_k = F_k - B_k K Lambda_inv_k then has the closed loop F_k by construction.
    """
    S = [np.eye(n)] + [np.eye(n) + 0.3 * rng.standard_normal((n, n)) for _ in range(M - 1)]
    S.append(np.eye(n))
    d = rng.uniform(0.3, 1.1, size=(M, n)) * rng.choice([-1, 1], size=(M, n))
    F = np.array([S[k + 1] @ np.diag(d[k]) @ np.linalg.inv(S[k]) for k in range(M)])
    B = rng.standard_normal((M, n, nu))
    Li = rng.standard_normal((M + 1, m, n))
    K = rng.standard_normal((nu, m))
    A = np.array([F[k] - B[k] @ K @ Li[k] for k in range(M)])
    return A, B, Li, K, float(np.max(np.abs(np.prod(d, axis=0))))


def test_periodic_spectral_radius_known_product() -> None:
    rng = np.random.default_rng(11)
    A, B, Li, K, rho_expected = _periodic_system(rng)
    assert ce.periodic_spectral_radius(A, B, K, Li) == pytest.approx(rho_expected, rel=RHO_RTOL)
    # K = 0 (or None) is the open loop: the plain product of A_k
    Phi = np.eye(A.shape[1])
    for Ak in A:
        Phi = Ak @ Phi
    rho_open = float(np.max(np.abs(np.linalg.eigvals(Phi))))
    assert ce.periodic_spectral_radius(A, B, None, Li) == pytest.approx(rho_open, rel=RHO_RTOL)
    assert ce.periodic_spectral_radius(A, B, 0 * K, Li) == pytest.approx(rho_open, rel=RHO_RTOL)


def test_periodic_spectral_radius_survives_extreme_contraction() -> None:
    """60 factors of 1e-8 underflow a plain product (1e-480) but not the normalised one."""
    M, n = 60, 2
    A = np.array([np.diag([1e-8, 0.999]) for _ in range(M)])
    B = np.zeros((M, n, 1))
    Li = np.array([np.eye(n)] * (M + 1))
    rho = ce.periodic_spectral_radius(A, B, None, Li)
    assert rho == pytest.approx(0.999**M, rel=RHO_RTOL)


def test_certify_reports_stagewise_excess_and_stability() -> None:
    m = 2
    A_bar = np.diag([0.5, 0.8])
    Bk = np.zeros((m, 1))
    Ek = np.array([[1.0], [0.0]])
    weak, strong = np.array([[1.0, 0.0]]), np.array([[3.0, 0.0]])
    verts = [Vertex(Bk, Ek, weak)]
    P = 3
    B_bar = np.stack([Bk] * P)
    E_bar = np.stack([Ek] * P)
    C_bar = np.stack([weak, weak, strong])  # the last sample is not covered by the vertex
    A = np.stack([A_bar] * P)
    B = B_bar
    Li = np.stack([np.eye(m)] * (P + 1))
    K = np.zeros((1, m))
    h2_vertex = 1 / (1 - 0.25)
    mu = 1.5 * h2_vertex
    cert = ce.certify(
        "h2", A_bar, verts, B_bar, E_bar, C_bar, A, B, Li, K, mu, np.zeros((1, 1)), np.ones(1)
    )
    assert cert.holds and cert.stable
    assert not cert.holds_every_k  # sample 2 exceeds mu: the vertices do not cover it
    assert cert.max_vertex_norm_sq == pytest.approx(h2_vertex, rel=LYAP_RTOL)
    assert cert.stagewise_norm_sq[2] == pytest.approx(9 * h2_vertex, rel=LYAP_RTOL)
    assert cert.periodic_spectral_radius == pytest.approx(0.8**P, rel=RHO_RTOL)
    assert any("stagewise" in msg and "k=2" in msg for msg in cert.warnings)
    bad = ce.certify(
        "h2",
        A_bar,
        verts,
        B_bar,
        E_bar,
        C_bar,
        A,
        B,
        Li,
        K,
        0.5 * h2_vertex,
        np.zeros((1, 1)),
        np.ones(1),
    )
    assert not bad.holds and any("does not hold" in msg for msg in bad.warnings)
    covered = ce.certify(
        "h2", A_bar, verts, B_bar, E_bar, np.stack([weak] * P), A, B, Li, K, mu,
        np.zeros((1, 1)), np.ones(1),
    )  # fmt: skip
    assert covered.holds and covered.holds_every_k
