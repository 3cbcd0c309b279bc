"""Internal scaling of the LMI problem (trap 5: data in physical units are badly scaled).

The LMIs of Theorem 3 are solved for a rescaled system ``x = T x_s``, ``v = S_u v_s``,
``w_hat = sigma_w w_s``, ``z = sigma_z z_s`` (see :func:`choose_scaling`): ``T`` is a diagonal
unit scaling followed by symmetric whitening of a Gramian, ``S_u`` diagonal, ``sigma_w``,
``sigma_z`` scalars (so that the norm only changes by the factor ``sigma_z / sigma_w``). A
diagonal ``T`` alone was measured to be not enough: a realistic 12-state system mixed by a
similarity of condition number 39 made Clarabel fail (``NumericalError``) with every diagonal
scaling tried, and solve in 0.3 s once whitened.
"""

from __future__ import annotations

import threading
import warnings
from typing import Any

import numpy as np
from scipy.linalg import matrix_balance, solve_discrete_are, solve_discrete_lyapunov

from robustgait.analysis.certify import hinf_norm_sq, spectral_radius
from robustgait.analysis.lmi.records import Norm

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


def _dare_gain(A, B, Q, R):
    """Stabilising LQR gain ``K`` (``v = K x``) and cost matrix of the DARE, or ``None``."""
    try:
        if threading.current_thread() is threading.main_thread():
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                P = solve_discrete_are(A, B, Q, R)
        else:  # catch_warnings is not thread-safe: a thread's exit would restore the filters
            # of another thread's entry (the synth stage's caller filters scipy's warnings)
            P = solve_discrete_are(A, B, Q, R)
        K = -np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
    except (np.linalg.LinAlgError, ValueError):
        return None
    if not (np.all(np.isfinite(P)) and np.all(np.isfinite(K))):
        return None
    if spectral_radius(A + B @ K) >= 1.0:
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
    rho = spectral_radius(A_bar)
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
