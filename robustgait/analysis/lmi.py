"""H2- and H-infinity-optimal robust gains by the LMIs of Theorem 3 (eq. 19, 20).

The uncertain LTI system (17) in Floquet coordinates,
``xbar+ = Abar xbar + Bbar_l v + Ebar_l w``, with vertices ``l = 1..n_H`` of the polytope (16), is
closed by ``v = K xbar`` (eq. 22 in the original coordinates). The performance output is
``z = [Cbar_l xbar; W_v v]`` (the D term of the extended characterizations of de Oliveira, Geromel
and Bernussou 2002, Theorems 3/4; ``W_v = 0`` is the paper's (19)/(20) exactly) and the
disturbance is ``w = diag(w_scale) w_hat``. ``mu`` bounds ``||T_{w_hat -> z}||^2`` at every point
of the polytope (with the parameter-dependent Lyapunov matrix (21)).

Numerics
--------
*Scaling* (DESIGN trap 5). The data are in physical units and badly scaled, and in Floquet
coordinates the states are mixed by ``Lambda_k`` (condition numbers up to 1e3). The LMIs are solved
for a rescaled system ``x = T x_s``, ``v = S_u v_s``, ``w_hat = sigma_w w_s``, ``z = sigma_z z_s``
(see :func:`choose_scaling`): ``T`` is a diagonal unit scaling followed by symmetric whitening of
a Gramian, ``S_u`` diagonal, ``sigma_w``, ``sigma_z`` scalars (so that the norm only changes by the
factor ``sigma_z / sigma_w``). A diagonal ``T`` alone was measured to be not enough: a
realistic 12-state system mixed by a similarity of condition number 39 made Clarabel fail
(``NumericalError``) with every diagonal scaling tried, and solve in 0.3 s once whitened.

*Strictness.* ``> 0`` is imposed as ``>= eps I`` in the scaled problem. The identity blocks of
(19)/(20) are Schur-complemented away before solving (an exact equivalence for strict LMIs; it
makes every cone smaller); ``lmi_min_eig`` is recomputed on the paper-form blocks.

*Active set.* Clarabel factors a KKT system whose PSD blocks are dense; with the gain variables
``X, L`` shared by all vertices its cost per iteration grew like ``n_H^2.3`` (m = 16: 0.04 s for
one vertex, 0.36 s for 4, 14 s for 16). So the LMIs are solved over a few vertices at a time and
every other vertex is certified for the resulting ``(X, L)`` separately: with ``X, L`` fixed,
the smallest bound a vertex admits is given by the maximal solution of a matrix equation
``Q + Y Q^-1 Y^T = R`` (Engwerda, Ran and Rijkeboer 1993), computed by a structure-preserving
doubling iteration; vertices whose bound exceeds mu are added and the LMIs solved again. The
result is the optimum over all vertices (within ``ACTIVE_SET_RTOL``), certified at every vertex
by an explicit ``P_l`` (and ``W_l``) whose LMI eigenvalues are recomputed. Solves with many
vertices also re-enter ``X, L`` through a dense rotation (``DENSIFY_MIN_VERTICES``), which stops
the superlinear growth.

*Status.* ``SynthesisResult.status`` is the solver's word for the last solve. The returned mu is
certified independently of it (``scaling['certified']``, ``lmi_min_eig > 0``): on polytopes
Clarabel sometimes ends 'AlmostSolved' ('optimal_inaccurate') at the same mu.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import cvxpy as cp
import numpy as np
from scipy.linalg import matrix_balance, solve_discrete_are, solve_discrete_lyapunov

from robustgait.analysis.certify import hinf_norm_sq

__all__ = [
    "ACTIVE_SET_RTOL",
    "CHEAP_CONTROL_GAIN",
    "EPS_DEFAULT",
    "LMIError",
    "SynthesisResult",
    "Vertex",
    "choose_scaling",
    "synthesize",
    "vertex_bound",
]

#: Strictness margin of every LMI block (``M >= eps I``) in the *scaled* problem. The scaled
#: data and closed-loop Gramians are of order one, but robust optima have ``X`` and ``P_l`` with
#: eigenvalues up to ~5e2 (needed: capping them at 1e2 cost 1 % of mu), so the solver's relative
#: accuracy (~1e-8) is ~1e-5 in absolute terms; with a margin of 1e-6 its points violated the
#: recomputed blocks by up to 7e-6. The price of the margin is a relative loss in mu of ~1e-5..1e-4.
EPS_DEFAULT = 1e-5
#: ``||K||_2`` in the diagonal unit scaling of step 1 of :func:`choose_scaling` above which a
#: W_v = 0 synthesis is reported as cheap control (trap 5). In those units a typical state
#: deviation is 1 and a unit input moves the state as much as a unit disturbance, so a gain of
#: 100 answers a typical deviation with a hundred disturbances' worth of input: a deadbeat-like
#: gain. Measured (planar 6-state / SRB-like 12-state test systems, forces in N): 700 / 2900 with
#: W_v = 0, 0.6..2 / 26..95 with W_v = 1e-3 I; the unscaled prototype of DESIGN trap 5 had
#: ||K|| ~ 1e8 in physical units.
CHEAP_CONTROL_GAIN = 1e2
#: The Gramian that sets the unit scaling uses ``Abar`` contracted to at most this spectral
#: radius, so neutral or unstable modes still give finite, order-of-magnitude scales.
SCALING_RHO_CAP = 0.99
#: Relative floor of the unit scales (states nobody excites), per pass; the unit scaling is
#: computed ``SCALING_PASSES`` times, each time in the coordinates of the previous pass.
SCALE_FLOOR = 1e-6
SCALING_PASSES = 3
#: Regularisation of the input weight in the scaling-only DAREs when ``W_v`` is (near) singular,
#: relative to the output weight; it only sets orders of magnitude.
SCALING_R_REG = 1e-6
#: Relative floor of the closed-loop (step 2) scales and whitening: directions the nominal
#: closed loop barely excites are not blown up by more than this factor.
SCALING_CL_FLOOR = 1e-3
#: Frequency grid of the H-infinity estimate that sets the output scale (only an order of
#: magnitude is needed).
SCALING_HINF_GRID = 128
#: The vertex certificates (explicit ``P_l``, ``W_l`` for the solver's ``X, L``) use the margin
#: ``CERT_EPS_FACTOR * eps``: the solver meets its own margin only up to its accuracy, and the
#: certified mu is the exact bound of that ``(X, L)`` at the smaller margin.
CERT_EPS_FACTOR = 0.01
#: The active set is only used from this many vertices on (below, one solve over all vertices
#: is cheaper than the rounds), and starts with ``ACTIVE_SET_INITIAL`` vertices (those with the
#: largest nominal estimate).
ACTIVE_SET_MIN_VERTICES = 5
ACTIVE_SET_INITIAL = 2
#: From this many vertices in one solve on, the shared variables are entered as ``X = X_r U^T``,
#: ``L = L_r U^T`` with a fixed dense orthogonal ``U`` (``K = L X^-1`` is unchanged). Every cone
#: entry then depends on every shared variable, which makes the solver's fill-reducing ordering
#: eliminate the cones first; without it the cost per iteration grew like n^2.3 (m = 16, three
#: iterations: 6.5 s instead of 37 s for 16 vertices, 3.0 s instead of 6.5 s for 8, equal at 4).
#: It costs accuracy, though: on the 6-vertex test system Clarabel then ended 'AlmostSolved'
#: (same mu to 1e-6) where it had converged, so it is only used where the slowdown is large.
DENSIFY_MIN_VERTICES = 10
#: Per round, the worst violated vertices are added, at most ``max(ACTIVE_SET_ADD, n_active)``
#: of them (so the active set at most doubles: few rounds even when many vertices matter).
ACTIVE_SET_ADD = 3
#: When the active and the violated vertices together exceed this fraction of all vertices, the
#: next solve takes all of them (on a trot-like 60-sample test, H2 ended with all 60 active after
#: seven rounds, 438 s; H-infinity with 49 after six, 258 s).
ACTIVE_SET_FULL_FRACTION = 0.5
#: A vertex outside the active set is accepted if its certified bound is at most
#: ``mu_active * (1 + ACTIVE_SET_RTOL)``; the returned mu is then within this factor of the
#: optimum over all vertices (the active-set optimum is a lower bound of it).
ACTIVE_SET_RTOL = 1e-4
#: Doubling iteration: relative step size at which it has converged, its iteration cap, and the
#: relative residual of ``Q + Y Q^-1 Y^T = R`` accepted at the end.
SDA_TOL = 1e-14
SDA_MAX_ITER = 100
SDA_RESIDUAL = 1e-9
#: Relative accuracy of the H-infinity vertex bound found by bisection on mu, and the number of
#: factor-4 steps the bracketing may take either way (4^60 ~ 1e36).
HINF_BISECT_RTOL = 1e-7
HINF_BRACKET_STEPS = 60

Norm = Literal["h2", "hinf"]


class LMIError(RuntimeError):
    """Malformed input to :func:`synthesize` (shapes, non-finite data, unknown norm)."""


@dataclass(frozen=True)
class Vertex:
    """One vertex ``H^l`` of the polytope (16): ``(Bbar^l, Ebar^l, Cbar^l)`` in physical units."""

    B_bar: np.ndarray
    E_bar: np.ndarray
    C_bar: np.ndarray


@dataclass(frozen=True)
class SynthesisResult:
    """Outcome of :func:`synthesize`.

    Attributes
    ----------
    K : ndarray (nu, m)
        Gain ``K = L X^{-1}`` in physical units (scaling undone); NaN if no solution was returned.
    mu : float
        Certified bound on ``||T||^2`` (norm squared, Theorem 3) over the whole polytope, in
        physical units (DESIGN §4); ``inf`` if no solution was returned.
    status : str
        ``'optimal'`` or the solver's word (``'optimal_inaccurate'``, ``'infeasible'``, ...).
    solve_time_s : float
        Wall time of scaling, problem construction, all solves and the vertex certificates.
    lmi_min_eig : float
        Smallest eigenvalue over all vertices of the paper-form blocks of (19) (and the scalars
        ``mu - trace(W_l)``) or (20), with the D term, in the scaled problem, recomputed in numpy
        at the returned point. The bound is certified when it is positive.
    scaling : dict
        The internal scaling (see :func:`choose_scaling`) and, for the record, ``eps``,
        ``K_scaled_norm``, ``active_vertices``, ``rounds``, ``vertex_mu`` (n_H,) (the bound
        certified at each vertex for the returned gain, physical units), ``solver_iterations``
        and ``certified`` (``lmi_min_eig > 0``: mu holds whatever the solver's status word).
    """

    K: np.ndarray
    mu: float
    status: str
    solve_time_s: float
    lmi_min_eig: float
    scaling: dict = field(default_factory=dict)


# --------------------------------------------------------------------------- input handling


def _as_array(name: str, a, ndim: int) -> np.ndarray:
    try:
        arr = np.asarray(a, dtype=float)
    except (TypeError, ValueError) as exc:
        raise LMIError(f"{name} is not a real array: {exc}") from exc
    if arr.ndim != ndim:
        raise LMIError(f"{name} must have {ndim} dimensions, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise LMIError(f"{name} has non-finite entries")
    return arr


def _validate(A_bar, vertices, W_v, w_scale):
    A = _as_array("A_bar", A_bar, 2)
    m = A.shape[0]
    if A.shape != (m, m) or m == 0:
        raise LMIError(f"A_bar must be square and non-empty, got {A.shape}")
    if len(vertices) == 0:
        raise LMIError("at least one vertex is needed")
    Bs, Es, Cs = [], [], []
    for i, v in enumerate(vertices):
        try:
            B, E, C = v if isinstance(v, tuple | list) else (v.B_bar, v.E_bar, v.C_bar)
        except (AttributeError, ValueError) as exc:
            raise LMIError(f"vertex {i} is not a Vertex / (B, E, C) triple") from exc
        Bs.append(_as_array(f"vertex {i} B_bar", B, 2))
        Es.append(_as_array(f"vertex {i} E_bar", E, 2))
        Cs.append(_as_array(f"vertex {i} C_bar", C, 2))
    nu, nw, nz = Bs[0].shape[1], Es[0].shape[1], Cs[0].shape[0]
    for i, (B, E, C) in enumerate(zip(Bs, Es, Cs, strict=True)):
        if B.shape != (m, nu) or E.shape != (m, nw) or C.shape != (nz, m):
            raise LMIError(
                f"vertex {i}: shapes B {B.shape}, E {E.shape}, C {C.shape} do not match "
                f"(m, nu)=({m}, {nu}), (m, nw)=({m}, {nw}), (nz, m)=({nz}, {m})"
            )
    if nw == 0:
        raise LMIError("the disturbance has no channels (nw = 0)")
    Wv = _as_array("W_v", W_v, 2)
    if Wv.shape[1] != nu:
        raise LMIError(f"W_v must have nu={nu} columns, got {Wv.shape}")
    w = _as_array("w_scale", np.reshape(w_scale, -1), 1)
    if w.shape != (nw,) or np.any(w <= 0):
        raise LMIError(f"w_scale must be ({nw},) and positive, got {w}")
    return A, np.array(Bs), np.array(Es), np.array(Cs), Wv, w


def _compress_rows(W: np.ndarray) -> np.ndarray:
    """Rows ``S_r V_r^T`` with ``W^T W = (S_r V_r^T)^T (S_r V_r^T)``.

    The norms of T only depend on ``z^T z``, so the D term can be replaced by its nonzero
    singular directions (fewer rows in the LMIs, and none when ``W_v = 0``).
    """
    if W.size == 0:
        return np.zeros((0, W.shape[1]))
    _, s, Vt = np.linalg.svd(W, full_matrices=False)
    keep = s > max(W.shape) * np.finfo(float).eps * (s[0] if s.size else 0.0)
    return s[keep, None] * Vt[keep]


# --------------------------------------------------------------------------- scaling


def _spectral_radius(A: np.ndarray) -> float:
    return float(np.max(np.abs(np.linalg.eigvals(A))))


def _dare_gain(A, B, Q, R):
    """Stabilising LQR gain ``K`` (``v = K x``) and cost matrix of the DARE, or ``None``."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            P = solve_discrete_are(A, B, Q, R)
        K = -np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
    except (np.linalg.LinAlgError, ValueError):
        return None
    if not (np.all(np.isfinite(P)) and np.all(np.isfinite(K))):
        return None
    if _spectral_radius(A + B @ K) >= 1.0:
        return None
    return K, 0.5 * (P + P.T)


def _sqrt_psd(G: np.ndarray, floor: float) -> tuple[np.ndarray, np.ndarray]:
    """Symmetric square root ``S`` of ``G`` and ``S^-1``, eigenvalues floored at
    ``floor * max eig``, so that ``S^-1 G S^-1`` is close to the identity."""
    lam, U = np.linalg.eigh(0.5 * (G + G.T))
    lam = np.maximum(lam, floor * max(float(lam[-1]), np.finfo(float).tiny))
    r = np.sqrt(lam)
    return (U * r) @ U.T, (U / r) @ U.T


def choose_scaling(
    A_bar: np.ndarray,
    B: np.ndarray,
    E: np.ndarray,
    C: np.ndarray,
    D: np.ndarray,
    *,
    norm: Norm = "h2",
    whiten: bool = True,
) -> dict[str, Any]:
    """Choose the internal scaling of the LMI problem from the data.

    Parameters
    ----------
    A_bar : ndarray (m, m)
    B, E, C : ndarray (n_H, m, nu), (n_H, m, nw), (n_H, nz, m)
        Vertex data; ``E`` already includes ``diag(w_scale)``.
    D : ndarray (q, nu)
        The (row-compressed) D term ``W_v``.
    norm : {'h2', 'hinf'}
        Which norm the output scale estimates (see step 2).
    whiten : bool
        Whiten the Gramians by full symmetric transformations (default); ``False`` keeps ``T``
        diagonal (for comparison only: it fails on mixed coordinates).

    Returns
    -------
    dict
        ``state`` (m, m) = T and ``state_inv`` = T^-1 (``x = T x_s``); ``input`` (nu,) =
        diag(S_u); ``disturbance`` = sigma_w; ``output`` = sigma_z; ``mu_factor`` =
        (sigma_z / sigma_w)^2 (physical mu = factor * scaled mu); ``vertex_mu_estimate`` (n_H,),
        the H2^2 of each vertex's own LQR gain (physical units, NaN where the DARE failed), and
        ``mu_estimate``, their maximum; ``stage`` (1, or 2 if the closed-loop step was done);
        ``state_1`` (m,), ``input_1`` (nu,): the diagonal unit scales of step 1.

    Notes
    -----
    The aim is that the *optimal* LMI variables are of order one: ``X`` and ``P_l`` are
    closed-loop Gramians, ``L = K X`` a state-input covariance, mu the norm squared.

    Step 1 (open loop, units): starting from a diagonal balancing of ``Abar``, ``SCALING_PASSES``
    times: each input column is sized so that a unit input moves the state as much as the largest
    unit disturbance, and the states are scaled by ``sqrt(diag(G))`` of the Gramian ``G`` of
    ``Abar`` (contracted to ``SCALING_RHO_CAP`` if needed) driven by the vertex average of
    ``E E^T + B S_u0^2 B^T``. Then ``G`` is whitened (its correlation matrix becomes the
    identity), the inputs are rescaled so that every column of ``T^-1 B S_u`` has norm 1 at the
    vertex where it is largest, and ``sigma_w`` makes ``max_l ||T^-1 E_l|| = 1``.

    Step 2 (closed loop, if some vertex's DARE has a stabilising solution): with each vertex's
    LQR gain ``K_l`` for ``Q = C_l^T C_l``, ``R = D^T D`` (+ ``SCALING_R_REG`` if singular) and its
    closed-loop Gramian ``G_l`` under the normalised disturbance, the states are scaled by
    ``sqrt(diag(mean G_l))`` and whitened again, the inputs by ``sqrt(diag(mean K_l G_l K_l^T))``
    (floors ``SCALING_CL_FLOOR``), and ``sigma_z^2 = max_l`` (H2^2 of vertex l under K_l): a lower
    bound of the robust H2 optimum, and the optimum itself for one vertex. Without step 2,
    ``sigma_z`` is the size of the scaled output matrix.
    """
    nH, m, nu = B.shape
    tiny = np.finfo(float).tiny
    # ---- step 1: units, open loop (repeated: a Gramian of badly scaled data is inaccurate)
    rho = _spectral_radius(A_bar)
    A_d = A_bar if rho < SCALING_RHO_CAP else A_bar * (SCALING_RHO_CAP / rho)
    # start from a diagonal balancing of Abar (Parlett-Reinsch): it removes gross unit
    # mismatches, in which the Lyapunov solves below are inaccurate
    _, (t, _) = matrix_balance(A_bar, permute=False, separate=True)
    t = np.asarray(t, dtype=float)
    corr = np.eye(m)
    for _ in range(SCALING_PASSES):
        Bt = B / t[None, :, None]
        Et = E / t[None, :, None]
        e_ref = max(float(np.linalg.norm(Ek, 2)) for Ek in Et)
        e_ref = e_ref if e_ref > 0 else 1.0
        bcol = np.max(np.linalg.norm(Bt, axis=1), axis=0) if nu else np.zeros(0)
        su0 = np.where(bcol > tiny, e_ref / np.where(bcol > tiny, bcol, 1.0), 1.0)
        Q = np.mean(
            [Ek @ Ek.T + (Bk * su0**2) @ Bk.T for Bk, Ek in zip(Bt, Et, strict=True)], axis=0
        )
        try:
            G = solve_discrete_lyapunov(A_d * (t[None, :] / t[:, None]), Q)
        except (np.linalg.LinAlgError, ValueError):
            break
        G = 0.5 * (G + G.T)
        d = np.sqrt(np.clip(np.diag(G), 0.0, None))
        if not (np.all(np.isfinite(G)) and np.max(d, initial=0.0) > 0):
            break
        d = np.maximum(d, SCALE_FLOOR * np.max(d))
        t = t * d
        corr = G / np.outer(d, d)
    T, Ti = np.diag(t), np.diag(1.0 / t)
    if whiten:
        S, Si = _sqrt_psd(corr, SCALE_FLOOR**2)
        T, Ti = T @ S, Si @ Ti
    Bt = Ti[None] @ B
    Et = Ti[None] @ E
    e_s = max(float(np.linalg.norm(Ek, 2)) for Ek in Et)
    sigma_w = 1.0 / e_s if e_s > 0 else 1.0
    bcol_s = np.max(np.linalg.norm(Bt, axis=1), axis=0) if nu else np.zeros(0)
    used = bcol_s > tiny
    su = np.where(used, 1.0 / np.where(used, bcol_s, 1.0), 1.0)
    t1 = t.copy()
    bcol_1 = np.max(np.linalg.norm(B / t[None, :, None], axis=1), axis=0) if nu else np.zeros(0)
    su1 = np.where(bcol_1 > tiny, 1.0 / np.where(bcol_1 > tiny, bcol_1, 1.0), 1.0)
    # ---- step 2: closed loops of the vertex-wise LQR gains
    A_s = Ti @ A_bar @ T
    Bs = Bt * su[None, None, :]
    Es = Et * sigma_w
    Cs = C @ T[None]
    D_s = D * su[None, :]
    size_z = max(
        float(np.max(np.linalg.norm(Cs, ord=2, axis=(1, 2)))),
        float(np.linalg.norm(D_s, 2)) if D_s.size else 0.0,
    )
    size_z = size_z if size_z > 0 else 1.0
    R = D_s.T @ D_s
    if nu and np.linalg.eigvalsh(R)[0] <= SCALING_R_REG * size_z**2:
        R = R + SCALING_R_REG * size_z**2 * np.eye(nu)
    Js = np.full(nH, np.nan)
    Gs, Us = [], []
    for i, (Bk, Ek, Ck) in enumerate(zip(Bs, Es, Cs, strict=True)):
        lqr = _dare_gain(A_s, Bk, Ck.T @ Ck, R) if nu and np.any(Bk) else None
        if lqr is None:
            continue
        K0 = lqr[0]
        try:
            G0 = solve_discrete_lyapunov(A_s + Bk @ K0, Ek @ Ek.T)
        except (np.linalg.LinAlgError, ValueError):
            continue
        G0 = 0.5 * (G0 + G0.T)
        U0 = K0 @ G0 @ K0.T
        if norm == "hinf":
            Jk = hinf_norm_sq(
                A_s + Bk @ K0, Ek, np.vstack([Ck, D_s @ K0]), n_grid=SCALING_HINF_GRID
            )
        else:
            Jk = float(np.trace(Ck @ G0 @ Ck.T) + np.trace(D_s @ U0 @ D_s.T))
        if np.isfinite(Jk) and Jk > 0 and np.all(np.isfinite(G0)) and np.all(np.isfinite(U0)):
            Js[i] = Jk
            Gs.append(G0)
            Us.append(U0)
    stage = 1
    if Gs:
        G0 = np.mean(Gs, axis=0)
        U0 = np.mean(Us, axis=0)
        g = np.sqrt(np.clip(np.diag(G0), 0.0, None))
        u = np.sqrt(np.clip(np.diag(U0), 0.0, None))
        if np.max(g) > 0:
            g = np.maximum(g, SCALING_CL_FLOOR * np.max(g))
            umax = np.max(u[used]) if np.any(used) else 0.0
            u = np.where(used & (umax > 0), np.maximum(u, SCALING_CL_FLOOR * umax), 1.0)
            T2, T2i = np.diag(g), np.diag(1.0 / g)
            if whiten:
                S, Si = _sqrt_psd(G0 / np.outer(g, g), SCALING_CL_FLOOR**2)
                T2, T2i = T2 @ S, Si @ T2i
            T, Ti = T @ T2, T2i @ Ti
            su = su * u
            stage = 2
    sigma_z = float(np.sqrt(np.nanmax(Js))) if stage == 2 else size_z
    mu_factor = (sigma_z / sigma_w) ** 2
    return {
        "state": T,
        "state_inv": Ti,
        "input": su,
        "disturbance": float(sigma_w),
        "output": float(sigma_z),
        "mu_factor": float(mu_factor),
        "vertex_mu_estimate": Js / sigma_w**2,
        "mu_estimate": float(np.nanmax(Js) / sigma_w**2) if stage == 2 else float("nan"),
        "stage": stage,
        "state_1": t1,
        "input_1": su1,
    }


# --------------------------------------------------------------------------- LMI blocks


def _any_cvx(*ops) -> bool:
    return any(isinstance(o, cp.Expression) for o in ops)


def _stack_output(C, D, X, L):
    """``[C X; D L]``: the performance output ``z = [C x; D v]`` times ``X`` (``L = K X``)."""
    if D.shape[0] == 0:
        return C @ X
    if _any_cvx(X, L):
        return cp.vstack([C @ X, D @ L])
    return np.vstack([C @ X, D @ L])


def _blocks_h2(A, B, E, C, D, X, L, P, W, *, reduced: bool):
    """The two matrix blocks of (19) with the D term, for numpy or cvxpy operands.

    ``reduced`` Schur-complements the identity block of the second one away:
    ``[[P - E E^T, A X + B L], [., X + X^T - P]]``.
    """
    m, nw = E.shape
    AXBL = A @ X + B @ L
    S = X + X.T - P
    Z = _stack_output(C, D, X, L)
    bm = cp.bmat if _any_cvx(X, L, P, W) else np.block
    M1 = bm([[W, Z], [Z.T, S]])
    if reduced:
        M2 = bm([[P - E @ E.T, AXBL], [AXBL.T, S]])
    else:
        M2 = bm(
            [
                [P, AXBL, E],
                [AXBL.T, S, np.zeros((m, nw))],
                [E.T, np.zeros((nw, m)), np.eye(nw)],
            ]
        )
    return M1, M2


def _block_hinf(A, B, E, C, D, X, L, P, mu, *, reduced: bool):
    """The matrix block of (20) with the D term, for numpy or cvxpy operands.

    ``reduced`` Schur-complements the identity (disturbance) block away.
    """
    m, nw = E.shape
    AXBL = A @ X + B @ L
    S = X + X.T - P
    Z = _stack_output(C, D, X, L)
    q = Z.shape[0]
    bm = cp.bmat if _any_cvx(X, L, P, mu) else np.block
    if reduced:
        return bm(
            [
                [P - E @ E.T, AXBL, np.zeros((m, q))],
                [AXBL.T, S, Z.T],
                [np.zeros((q, m)), Z, mu * np.eye(q)],
            ]
        )
    return bm(
        [
            [P, AXBL, E, np.zeros((m, q))],
            [AXBL.T, S, np.zeros((m, nw)), Z.T],
            [E.T, np.zeros((nw, m)), np.eye(nw), np.zeros((nw, q))],
            [np.zeros((q, m)), Z, np.zeros((q, nw)), mu * np.eye(q)],
        ]
    )


def _sym(M):
    return 0.5 * (M + M.T)


def _min_eig(M: np.ndarray) -> float:
    return float(np.linalg.eigvalsh(_sym(M))[0])


def _paper_min_eig(norm, A, B, E, C, D, X, L, P, W, mu) -> float:
    """Smallest eigenvalue of the paper-form blocks of (19)/(20) at one vertex."""
    if norm == "h2":
        M1, M2 = _blocks_h2(A, B, E, C, D, X, L, P, W, reduced=False)
        return min(_min_eig(M1), _min_eig(M2), mu - float(np.trace(W)))
    return _min_eig(_block_hinf(A, B, E, C, D, X, L, P, mu, reduced=False))


# --------------------------------------------------------------------------- vertex certificates


def _sda_max_solution(Y: np.ndarray, R: np.ndarray) -> np.ndarray | None:
    """Maximal positive definite solution of ``Q + Y Q^-1 Y^T = R``, or ``None``.

    Structure-preserving doubling for ``X + A^T X^-1 A = R`` with ``A = Y^T`` (Lin and Xu 2006):
    ``A_{k+1} = A_k W_k^-1 A_k``, ``Q_{k+1} = Q_k - A_k^T W_k^-1 A_k``,
    ``P_{k+1} = P_k + A_k W_k^-1 A_k^T``, ``W_k = Q_k - P_k``, from ``A_0 = A, Q_0 = R, P_0 = 0``;
    ``Q_k`` decreases to the maximal solution, quadratically when it exists with margin. ``None``
    when ``W_k`` loses definiteness (no positive definite solution), or on no convergence.
    """
    Ak, Qk = Y.T.copy(), _sym(R)
    Pk = np.zeros_like(Qk)
    for _ in range(SDA_MAX_ITER):
        Wk = Qk - Pk
        try:
            cW = np.linalg.cholesky(Wk)
        except np.linalg.LinAlgError:
            return None
        WiA = np.linalg.solve(cW.T, np.linalg.solve(cW, Ak))
        WiAt = np.linalg.solve(cW.T, np.linalg.solve(cW, Ak.T))
        Qn = _sym(Qk - Ak.T @ WiA)
        Pk = _sym(Pk + Ak @ WiAt)
        Ak = Ak @ WiA
        step = float(np.linalg.norm(Qn - Qk))
        Qk = Qn
        if not np.all(np.isfinite(Qk)):
            return None
        if step <= SDA_TOL * float(np.linalg.norm(Qk)):
            break
    try:
        np.linalg.cholesky(Qk)
    except np.linalg.LinAlgError:
        return None
    res = float(np.linalg.norm(Qk + Y @ np.linalg.solve(Qk, Y.T) - R))
    if not res <= SDA_RESIDUAL * max(float(np.linalg.norm(R)), 1.0):
        return None
    return Qk


def vertex_bound(
    norm: Norm,
    A: np.ndarray,
    B: np.ndarray,
    E: np.ndarray,
    C: np.ndarray,
    D: np.ndarray,
    X: np.ndarray,
    L: np.ndarray,
    eps: float,
    *,
    mu_hint: float = np.inf,
    mu_max: float = np.inf,
) -> tuple[float, np.ndarray | None, np.ndarray | None]:
    """Smallest bound one vertex certifies for fixed ``(X, L)``, with its ``P`` (and ``W``).

    With ``X, L`` fixed, (19)/(20) at one vertex (reduced forms, margin ``eps``) are feasible in
    ``P`` iff ``Q + Y Q^-1 Y^T <= R`` has a solution ``Q > 0``, where ``Y = A X + B L``,
    ``Z = [C X; D L]`` and, with ``Q = X + X^T - P - eps I`` (H2) or
    ``Q = X + X^T - P - eps I - Z^T Z / (mu - eps)`` (H-infinity),
    ``R = X + X^T - E E^T - 2 eps I`` (H2) or that minus ``Z^T Z / (mu - eps)`` (H-infinity).
    The maximal solution ``Q+`` is the best ``P``; for H2 the bound is
    ``trace(Z Q+^-1 Z^T) + (q + 1) eps`` with ``W = eps I + Z Q+^-1 Z^T``, for H-infinity the
    smallest feasible mu is found by bisection (relative accuracy ``HINF_BISECT_RTOL``).

    Parameters
    ----------
    norm : {'h2', 'hinf'}
    A, B, E, C, D : scaled data of the vertex (``E`` including the disturbance scaling).
    X, L : the shared LMI variables.
    eps : strictness margin.
    mu_hint, mu_max : float
        H-infinity only: where the bisection starts, and above which it gives up (``inf``).

    Returns
    -------
    mu_l, P, W
        ``(inf, None, None)`` when the vertex cannot be certified with this ``(X, L)``;
        ``W`` is ``None`` for H-infinity.
    """
    m = A.shape[0]
    Y = A @ X + B @ L
    Z = _stack_output(C, D, X, L)
    q = Z.shape[0]
    H = X + X.T
    R0 = H - E @ E.T - 2.0 * eps * np.eye(m)
    ZtZ = Z.T @ Z
    if norm == "h2":
        Qp = _sda_max_solution(Y, R0)
        if Qp is None:
            return float("inf"), None, None
        ZQ = np.linalg.solve(Qp, Z.T)
        W = eps * np.eye(q) + _sym(Z @ ZQ)
        P = _sym(H - eps * np.eye(m) - Qp)
        return float(np.trace(W)) + eps, P, W

    if not np.any(ZtZ):  # no output: any mu > eps is certified iff the P-part is feasible
        Qp = _sda_max_solution(Y, R0)
        if Qp is None:
            return float("inf"), None, None
        return eps, _sym(H - eps * np.eye(m) - Qp), None

    def feasible(gamma: float) -> np.ndarray | None:
        return _sda_max_solution(Y, R0 - ZtZ / gamma)

    g = mu_hint - eps if np.isfinite(mu_hint) and mu_hint > eps else 1.0
    Qg = feasible(g)
    if Qg is None:  # bracket upwards
        if _sda_max_solution(Y, R0) is None:  # infeasible even for mu -> inf (monotone in mu)
            return float("inf"), None, None
        lo = g
        for _ in range(HINF_BRACKET_STEPS):
            lo, g = g, 4.0 * g
            if g + eps > mu_max:
                return float("inf"), None, None
            Qg = feasible(g)
            if Qg is not None:
                break
        if Qg is None:
            return float("inf"), None, None
        hi, Qhi = g, Qg
    else:  # bracket downwards
        hi, Qhi, lo = g, Qg, 0.0
        for _ in range(HINF_BRACKET_STEPS):
            Ql = feasible(hi / 4.0)
            if Ql is None:
                lo = hi / 4.0
                break
            hi, Qhi = hi / 4.0, Ql
    while hi - lo > HINF_BISECT_RTOL * hi:
        mid = 0.5 * (lo + hi)
        Qm = feasible(mid)
        if Qm is None:
            lo = mid
        else:
            hi, Qhi = mid, Qm
    P = _sym(H - eps * np.eye(m) - ZtZ / hi - Qhi)
    return hi + eps, P, None


# --------------------------------------------------------------------------- synthesis


def _rotation(m: int) -> np.ndarray:
    """A fixed dense orthogonal matrix (QR of a seeded Gaussian matrix)."""
    Q, R = np.linalg.qr(np.random.default_rng(12345).standard_normal((m, m)))
    return Q * np.sign(np.diag(R))[None, :]


def _solve_lmis(norm, A_s, B_s, E_s, C_s, D_s, idx, eps, solver, solver_options):
    """Minimise mu over the vertices ``idx``; returns status, X, L, mu, {i: (P, W)}, iters."""
    nH, m, nu = B_s.shape
    q = C_s.shape[1] + D_s.shape[0]
    Xt = cp.Variable((m, m), name="X_rot")
    Lt = cp.Variable((nu, m), name="L_rot")
    if len(idx) >= DENSIFY_MIN_VERTICES:
        U = _rotation(m)
        X = Xt @ U.T
        L = Lt @ U.T
    else:
        X, L = Xt, Lt
    mu = cp.Variable(name="mu")
    P = {i: cp.Variable((m, m), symmetric=True, name=f"P{i}") for i in idx}
    W = {i: cp.Variable((q, q), symmetric=True, name=f"W{i}") for i in idx} if norm == "h2" else {}
    cons = []
    for i in idx:
        if norm == "h2":
            M1, M2 = _blocks_h2(A_s, B_s[i], E_s[i], C_s[i], D_s, X, L, P[i], W[i], reduced=True)
            cons += [
                _sym(M1) >> eps * np.eye(q + m),
                _sym(M2) >> eps * np.eye(2 * m),
                cp.trace(W[i]) + eps <= mu,
            ]
        else:
            M = _block_hinf(A_s, B_s[i], E_s[i], C_s[i], D_s, X, L, P[i], mu, reduced=True)
            cons.append(_sym(M) >> eps * np.eye(2 * m + q))
    prob = cp.Problem(cp.Minimize(mu), cons)
    try:
        with warnings.catch_warnings():  # the status is returned; no need to warn as well
            warnings.filterwarnings("ignore", message="Solution may be inaccurate")
            prob.solve(solver=solver, **(solver_options or {}))
        status = str(prob.status)
    except cp.SolverError as exc:
        status = f"solver_error: {exc}"
    iters = getattr(prob.solver_stats, "num_iters", None) if prob.solver_stats else None
    if Xt.value is None or Lt.value is None or mu.value is None:
        return status, None, None, None, {}, iters
    sol = {i: (_sym(P[i].value), _sym(W[i].value) if norm == "h2" else None) for i in idx}
    return status, np.asarray(X.value), np.asarray(L.value), float(mu.value), sol, iters


def _unstabilizable_vertices(A: np.ndarray, B: np.ndarray) -> list[int]:
    """Vertices with an eigenvalue ``|lambda| >= 1`` of ``Abar`` that ``Bbar_l`` cannot move (PBH).

    No gain stabilises such a vertex, so the LMIs are infeasible; an interior-point solver may
    only report that it stopped making progress, and this makes the status say why.
    """
    m = A.shape[0]
    lam = np.linalg.eigvals(A)
    bad = []
    for i, Bi in enumerate(B):
        for la in lam[np.abs(lam) >= 1.0]:
            M = np.hstack([A - la * np.eye(m), Bi])
            s = np.linalg.svd(M, compute_uv=False)
            if s[-1] <= 1e-10 * max(float(s[0]), 1.0):
                bad.append(i)
                break
    return bad


def _warn_cheap_control(norm: str, status: str, k_norm: float) -> None:
    """Warn about DESIGN trap 5 when a W_v = 0 synthesis shows its symptoms.

    The symptoms are a huge gain (``k_norm > CHEAP_CONTROL_GAIN`` in step-1 units of
    :func:`choose_scaling`) or a solver that did not converge cleanly (an inaccurate status or a
    solver error); a clean 'infeasible' is a different problem and is not reported here.
    """
    huge = not k_norm <= CHEAP_CONTROL_GAIN  # also NaN / inf
    troubled = status != "optimal" and "infeasible" not in status
    if np.isnan(k_norm) and not troubled:
        return
    if huge or troubled:
        warnings.warn(
            f"{norm} synthesis with W_v = 0: ||K|| = {k_norm:.3g} in scaled units "
            f"(threshold {CHEAP_CONTROL_GAIN:g}), solver status {status!r}. Without a penalty "
            "on v the LMIs (19)/(20) are a cheap-control problem: the optimum is a deadbeat-like "
            "gain that cancels disturbances with very large inputs, and unscaled it drives X "
            "towards singularity and the solver to 'inaccurate' (DESIGN trap 5). Use a nonzero "
            "W_v (z = [C xbar; W_v v]).",
            UserWarning,
            stacklevel=3,
        )


def synthesize(
    norm: Norm,
    A_bar: np.ndarray,
    vertices: Sequence[Vertex],
    W_v: np.ndarray,
    w_scale: np.ndarray,
    *,
    solver: str = "CLARABEL",
    eps: float = EPS_DEFAULT,
    active_set: bool = True,
    solver_options: dict | None = None,
) -> SynthesisResult:
    """Minimise mu subject to the LMIs of Theorem 3 over all vertices; return ``K = L X^-1``.

    H2 (eq. 19 with the D term): for every vertex l,
    ``trace(W_l) < mu``, ``[[W_l, [C_l X; D L]], [., X + X^T - P_l]] > 0`` and
    ``[[P_l, Abar X + B_l L, E_l], [., X + X^T - P_l, 0], [., ., I]] > 0``.

    H-infinity (eq. 20 with the D term): for every vertex l,
    ``[[P_l, Abar X + B_l L, E_l, 0], [., X + X^T - P_l, 0, [C_l X; D L]^T], [., ., I, 0],
    [., ., ., mu I]] > 0``, and then ``||T||_inf^2 < mu``.

    Here ``E_l = Ebar_l diag(w_scale)`` and ``D = W_v``. ``> 0`` is imposed as ``>= eps I`` on the
    Schur-reduced blocks of the scaled problem (see :func:`choose_scaling` and the module notes).

    Parameters
    ----------
    norm : {'h2', 'hinf'}
    A_bar : ndarray (m, m)
    vertices : sequence of Vertex
        The vertices (16), all with the same shapes.
    W_v : ndarray (nv, nu)
        Penalty on v in z (the D term); zeros reproduce the paper's LMIs (cheap control, trap 5).
    w_scale : ndarray (nw,)
        Positive disturbance scaling.
    solver : str
        cvxpy solver name.
    eps : float
        Strictness margin in scaled units (relative to the order-one scaled problem).
    active_set : bool
        Solve over a growing subset of vertices and certify the others separately (default);
        ``False`` solves the LMIs of all vertices at once (slow for many vertices).
    solver_options : dict, optional
        Passed to ``cvxpy.Problem.solve``.

    Returns
    -------
    SynthesisResult
        A non-optimal solver status is returned, not raised.

    Raises
    ------
    LMIError
        For malformed input only.

    Warns
    -----
    UserWarning
        When ``W_v = 0`` and the gain is huge or the solver struggled (cheap control, trap 5).
    """
    if norm not in ("h2", "hinf"):
        raise LMIError(f"norm must be 'h2' or 'hinf', got {norm!r}")
    if not (np.isfinite(eps) and eps >= 0):
        raise LMIError(f"eps must be finite and non-negative, got {eps}")
    A, B, E, C, Wv, w = _validate(A_bar, vertices, W_v, w_scale)
    nH, m, nu = B.shape
    D = _compress_rows(Wv)
    Ew = E * w[None, None, :]

    t0 = time.perf_counter()
    sc = choose_scaling(A, B, Ew, C, D, norm=norm)
    T, Ti = sc["state"], sc["state_inv"]
    su, sw, sz = sc["input"], sc["disturbance"], sc["output"]
    A_s = Ti @ A @ T
    B_s = (Ti[None] @ B) * su[None, None, :]
    E_s = (Ti[None] @ Ew) * sw
    C_s = (C @ T[None]) / sz
    D_s = D * su[None, :] / sz

    # initial active set: the vertices with the largest nominal estimate (failed DARE first)
    est = np.where(np.isfinite(sc["vertex_mu_estimate"]), sc["vertex_mu_estimate"], np.inf)
    order = [int(i) for i in np.argsort(-est, kind="stable")]
    if not active_set or nH < ACTIVE_SET_MIN_VERTICES:
        active = list(range(nH))
    else:
        active = sorted(order[:ACTIVE_SET_INITIAL])

    scaling: dict[str, Any] = dict(sc)
    scaling["eps"] = float(eps)
    rounds, iters = 0, []
    while True:
        rounds += 1
        status, Xv, Lv, mu_s, sol, it = _solve_lmis(
            norm, A_s, B_s, E_s, C_s, D_s, active, eps, solver, solver_options
        )
        iters.append(it)
        if Xv is None:
            break
        # certify every vertex for this (X, L); keep the solver's P_l where that is better
        bounds = np.full(nH, np.inf)
        cert: dict[int, tuple] = {}
        for i in range(nH):
            mu_i, P_i, W_i = vertex_bound(
                norm,
                A_s,
                B_s[i],
                E_s[i],
                C_s[i],
                D_s,
                Xv,
                Lv,
                CERT_EPS_FACTOR * eps,
                mu_hint=mu_s,
                mu_max=1e3 * mu_s,
            )
            if i in sol and not mu_i <= mu_s:
                mu_i, (P_i, W_i) = mu_s, sol[i]
            bounds[i], cert[i] = mu_i, (P_i, W_i)
        accept = mu_s * (1.0 + ACTIVE_SET_RTOL)
        bad = [i for i in range(nH) if i not in active and not bounds[i] <= accept]
        if not bad:
            break
        bad.sort(key=lambda i: -bounds[i])
        if len(active) + len(bad) > ACTIVE_SET_FULL_FRACTION * nH:
            active = list(range(nH))  # most vertices matter: one solve over all is cheaper
        else:
            active = sorted(active + bad[: max(ACTIVE_SET_ADD, len(active))])

    solve_time = time.perf_counter() - t0
    scaling.update(active_vertices=list(active), rounds=rounds, solver_iterations=iters)
    if Xv is None:
        bad_v = _unstabilizable_vertices(A, B)
        if bad_v and "infeasible" not in status:
            status = (
                f"infeasible: (Abar, Bbar) not stabilizable at vertices {bad_v} (solver: {status})"
            )
        scaling["K_scaled_norm"] = float("nan")
        scaling["vertex_mu"] = np.full(nH, np.inf)
        if D.shape[0] == 0:
            _warn_cheap_control(norm, status, float("nan"))
        return SynthesisResult(
            K=np.full((nu, m), np.nan),
            mu=float("inf"),
            status=status,
            solve_time_s=solve_time,
            lmi_min_eig=float("nan"),
            scaling=scaling,
        )

    mu_cert = float(np.max(bounds))
    eigs = [
        _paper_min_eig(norm, A_s, B_s[i], E_s[i], C_s[i], D_s, Xv, Lv, *cert[i], mu_cert)
        for i in range(nH)
    ]
    lmi_min_eig = float(min(eigs))
    try:
        K_s = np.linalg.solve(Xv.T, Lv.T).T
    except np.linalg.LinAlgError:
        K_s = np.full((nu, m), np.nan)
    K = (su[:, None] * K_s) @ Ti
    # gain in the step-1 unit scaling (a unit input moves the state about as much as a unit w)
    K_1 = K / sc["input_1"][:, None] * sc["state_1"][None, :]
    k_norm = float(np.linalg.norm(K_1, 2)) if np.all(np.isfinite(K_1)) else float("inf")
    scaling["K_scaled_norm"] = k_norm
    scaling["vertex_mu"] = bounds * sc["mu_factor"]
    scaling["certified"] = bool(lmi_min_eig > 0 and np.isfinite(mu_cert))
    if D.shape[0] == 0:
        _warn_cheap_control(norm, status, k_norm)
    return SynthesisResult(
        K=K,
        mu=mu_cert * sc["mu_factor"],
        status=status,
        solve_time_s=solve_time,
        lmi_min_eig=lmi_min_eig,
        scaling=scaling,
    )
