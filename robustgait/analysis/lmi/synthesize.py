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
*Scaling* (docs/design.md, trap 5). The data are in physical units and badly scaled, and in Floquet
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
from typing import Any

import cvxpy as cp
import numpy as np

from robustgait.analysis.lmi.blocks import block_hinf, blocks_h2, paper_min_eig, sym
from robustgait.analysis.lmi.records import (
    LMIError,
    Norm,
    SynthesisResult,
    Vertex,
    compress_rows,
    validate_inputs,
)
from robustgait.analysis.lmi.scaling import choose_scaling
from robustgait.analysis.lmi.vertex_bound import vertex_bound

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
#: W_v = 0, 0.6..2 / 26..95 with W_v = 1e-3 I; the unscaled prototype of docs/design.md, trap 5 had
#: ||K|| ~ 1e8 in physical units.
CHEAP_CONTROL_GAIN = 1e2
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


def _rotation(m: int) -> np.ndarray:
    """A fixed dense orthogonal matrix (QR of a seeded Gaussian matrix)."""
    Q, R = np.linalg.qr(np.random.default_rng(12345).standard_normal((m, m)))
    return Q * np.sign(np.diag(R))[None, :]


#: The warning cvxpy gives beside a status it returns anyway (the status is reported instead).
INACCURATE_WARNING = "Solution may be inaccurate"


def _solve_lmis(norm, A_s, B_s, E_s, C_s, D_s, idx, eps, solver, solver_options, quiet):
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
            M1, M2 = blocks_h2(A_s, B_s[i], E_s[i], C_s[i], D_s, X, L, P[i], W[i], reduced=True)
            cons += [
                sym(M1) >> eps * np.eye(q + m),
                sym(M2) >> eps * np.eye(2 * m),
                cp.trace(W[i]) + eps <= mu,
            ]
        else:
            M = block_hinf(A_s, B_s[i], E_s[i], C_s[i], D_s, X, L, P[i], mu, reduced=True)
            cons.append(sym(M) >> eps * np.eye(2 * m + q))
    prob = cp.Problem(cp.Minimize(mu), cons)
    try:
        if quiet:
            with warnings.catch_warnings():  # the status is returned; no need to warn as well
                warnings.filterwarnings("ignore", message=INACCURATE_WARNING)
                prob.solve(solver=solver, **(solver_options or {}))
        else:  # the caller filters it (catch_warnings is not thread-safe)
            prob.solve(solver=solver, **(solver_options or {}))
        status = str(prob.status)
    except cp.SolverError as exc:
        status = f"solver_error: {exc}"
    iters = getattr(prob.solver_stats, "num_iters", None) if prob.solver_stats else None
    if Xt.value is None or Lt.value is None or mu.value is None:
        return status, None, None, None, {}, iters
    sol = {i: (sym(P[i].value), sym(W[i].value) if norm == "h2" else None) for i in idx}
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
    """Warn about docs/design.md, trap 5 when a W_v = 0 synthesis shows its symptoms.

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
            "towards singularity and the solver to 'inaccurate' (docs/design.md, trap 5). Use a "
            "nonzero W_v (z = [C xbar; W_v v]).",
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
    quiet_solver: bool = True,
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
    quiet_solver : bool
        Silence cvxpy's :data:`INACCURATE_WARNING` here (the status says it); ``False`` leaves
        that to the caller, which must then filter it itself: ``warnings.catch_warnings`` is
        not thread-safe, and the synth stage solves the two norms in two threads.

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
    A, B, E, C, Wv, w = validate_inputs(A_bar, vertices, W_v, w_scale)
    nH, m, nu = B.shape
    D = compress_rows(Wv)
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
            norm, A_s, B_s, E_s, C_s, D_s, active, eps, solver, solver_options, quiet_solver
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
        paper_min_eig(norm, A_s, B_s[i], E_s[i], C_s[i], D_s, Xv, Lv, *cert[i], mu_cert)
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
