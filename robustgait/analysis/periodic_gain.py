"""A gain designed on the periodic closed loop itself: K minimizing the certified periodic H2
norm (:mod:`robustgait.analysis.certify.periodic_h2`) of

.. math:: z_{k+1} = (A_k + B_k K \\Lambda^{-1}_k) z_k + G_k w_k, \\qquad
          y_k = (C_k + D_k K \\Lambda^{-1}_k) z_k ,

the robust law of eq. (22) (``v = K Lambda_inv_k dz``, one K in the Floquet coordinates of
Theorem 2) on the exact linearization (9), with the disturbance optionally shaped by a
first-order filter. Theorem 3 bounds a norm over frozen vertices of the polytope (16); this
design minimizes the norm of the periodic system the law is applied to, the quantity that
ranks survival (the tune stage's). The gradient is the adjoint of the periodic Lyapunov
recursion (checked against central differences in the tests); L-BFGS-B searches from K = 0
(the normal MPC), and every iterate keeps the periodic spectral radius below 1 (a step that
leaves the stable set is rejected by an infinite cost).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_discrete_lyapunov
from scipy.optimize import minimize

from robustgait.analysis.certify.periodic import periodic_product, spectral_radius
from robustgait.analysis.certify.periodic_h2 import PeriodicH2, periodic_h2, shaped


@dataclass(frozen=True)
class PeriodicGain:
    K: np.ndarray  # (nu, m)
    h2: PeriodicH2  # of the closed loop, output (C + D K Lambda_inv)
    h2_open: float  # sqrt(norm_sq) of the normal MPC (K = 0)
    iterations: int
    message: str


def law_term(B: np.ndarray, K: np.ndarray, Li: np.ndarray) -> np.ndarray:
    """B_k K Lambda_inv_k (M, n, n') for B (M, n, nu), K (nu, m), Li (M, m, n'): what the robust
    law v = K Lambda_inv_k dz adds to a state (or output) matrix. Two batched products,
    about 100x faster than the three-operand einsum, equal to rounding."""
    return (B @ K) @ Li


def _closed(A, B, G, C, D, Li, K, a):
    return shaped(A + law_term(B, K, Li), G, C + law_term(D, K, Li), a)


def cost_and_gradient(K: np.ndarray, A, B, G, C, D, Li, a: float) -> tuple[float, np.ndarray]:
    """J(K) = (1/M) sum_k tr(y-covariance) and dJ/dK by the adjoint recursion."""
    Fa, Ga, Ca = _closed(A, B, G, C, D, Li, K, a)
    M, n = A.shape[0], A.shape[1]
    Phi = periodic_product(Fa)
    if not spectral_radius(Phi) < 1:
        return np.inf, np.zeros_like(K)
    Q0 = np.zeros_like(Phi)
    for k in range(M):
        Q0 = Fa[k] @ Q0 @ Fa[k].T + Ga[k] @ Ga[k].T
    P = np.empty((M + 1, *Phi.shape))
    P[0] = solve_discrete_lyapunov(Phi, Q0)
    for k in range(M):
        P[k + 1] = Fa[k] @ P[k] @ Fa[k].T + Ga[k] @ Ga[k].T
    R = np.zeros_like(Phi)
    for k in range(M - 1, -1, -1):
        R = Fa[k].T @ R @ Fa[k] + Ca[k].T @ Ca[k] / M
    Q = np.empty_like(P)
    Q[M] = Q[0] = solve_discrete_lyapunov(Phi.T, R)
    for k in range(M - 1, 0, -1):
        Q[k] = Fa[k].T @ Q[k + 1] @ Fa[k] + Ca[k].T @ Ca[k] / M
    J = float(sum(np.trace(Ca[k] @ P[k] @ Ca[k].T) for k in range(M)) / M)
    grad = np.zeros_like(K)
    for k in range(M):
        dF = 2.0 * (Q[k + 1] @ Fa[k] @ P[k])[:n, :n]
        grad += B[k].T @ dF @ Li[k].T
        grad += (2.0 / M) * D[k].T @ (Ca[k] @ P[k])[:, :n] @ Li[k].T
    return J, grad


def periodic_h2_gain(
    A: np.ndarray,
    B: np.ndarray,
    G: np.ndarray,
    C: np.ndarray,
    D: np.ndarray,
    Lambda_inv: np.ndarray,
    a: float,
    maxiter: int = 300,
    mask: np.ndarray | None = None,
) -> PeriodicGain:
    """The gain of least periodic H2 norm (module docstring); A (M,n,n), B (M,n,nu),
    G (M,n,nw) = E diag(w_scale), C (M,nz,n), D (M,nz,nu), Lambda_inv (>= M, m, n).
    ``mask`` (nu, m) bool, when given, frees only those entries of K (the others stay 0):
    a structured gain, for example two inputs that see different coordinates stacked in
    Lambda_inv."""
    M = A.shape[0]
    Li = np.asarray(Lambda_inv)[:M]
    nu, m = B.shape[2], Li.shape[1]
    free = np.ones((nu, m), dtype=bool) if mask is None else np.asarray(mask, dtype=bool)

    def gain(theta: np.ndarray) -> np.ndarray:
        K = np.zeros((nu, m))
        K[free] = theta
        return K

    def fun(theta: np.ndarray) -> tuple[float, np.ndarray]:
        J, g = cost_and_gradient(gain(theta), A, B, G, C, D, Li, a)
        return J, g[free]

    res = minimize(fun, np.zeros(int(free.sum())), jac=True, method="L-BFGS-B",
                   options={"maxiter": maxiter})  # fmt: skip
    K = gain(res.x)
    h2 = periodic_h2(*_closed(A, B, G, C, D, Li, K, a))
    open_ = periodic_h2(*_closed(A, B, G, C, D, Li, np.zeros_like(K), a))
    return PeriodicGain(K, h2, float(np.sqrt(open_.norm_sq)), int(res.nit), str(res.message))
