"""The H2 norm of a periodic LTV system, from its periodic Lyapunov solution.

For ``x_{k+1} = A_k x_k + G_k w_k``, ``z_k = C_k x_k`` with unit white ``w`` and M-periodic
data, the stationary state covariance is the M-periodic solution of

.. math:: P_{k+1} = A_k P_k A_k^T + G_k G_k^T ,

and the H2 norm (the rms response per sample) is ``sqrt((1/M) sum_k tr(C_k P_k C_k^T))``. It is
the periodic generalisation of eq. (18)'s H2 norm. ``P_0`` solves the discrete Lyapunov
equation of the monodromy ``Phi = A_{M-1} ... A_0`` (eq. 13),
``P_0 = Phi P_0 Phi^T + sum_k Phi_{M,k+1} G_k G_k^T Phi_{M,k+1}^T``; the others follow by
the recursion. The result is *certified* a posteriori: ``rho(Phi) < 1``, the recursion closes
(``P_M = P_0`` to :data:`PERIODIC_RTOL`) and every ``P_k`` is positive semidefinite.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_discrete_lyapunov

from robustgait.analysis.certify.periodic import periodic_product, spectral_radius

#: Relative closure ``||P_M - P_0|| / ||P_0||`` a certified solution must reach.
PERIODIC_RTOL = 1e-8


@dataclass(frozen=True)
class PeriodicH2:
    """The periodic H2 norm, its certificate and the covariances behind it."""

    norm_sq: float  # (1/M) sum_k tr(C_k P_k C_k^T)
    per_row_sq: np.ndarray  # (nz,) the same, per output row (the rows' shares of norm_sq)
    P: np.ndarray  # (M+1, n, n) periodic covariances, P[M] = P[0]
    rho: float  # spectral radius of the monodromy
    closure: float  # ||P_M - P_0|| / ||P_0|| before P[M] is set to P[0]
    min_eig: float  # smallest eigenvalue over the P_k (relative to the largest)

    @property
    def certified(self) -> bool:
        return bool(self.rho < 1 and self.closure <= PERIODIC_RTOL and self.min_eig > -1e-9)


def shaped(
    A: np.ndarray, G: np.ndarray, C: np.ndarray, a: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The system driven through a first-order low-pass ``w_{k+1} = a w_k + sqrt(1-a^2) w_hat``
    (a discretized Ornstein-Uhlenbeck force of unit variance): state ``[x; w]``. ``a = 0`` is
    white noise ``w = w_hat`` entering one sample later, which has the same H2 norm."""
    M, n, nw = G.shape
    A_aug = np.zeros((M, n + nw, n + nw))
    A_aug[:, :n, :n] = A
    A_aug[:, :n, n:] = G
    A_aug[:, n:, n:] = a * np.eye(nw)
    G_aug = np.zeros((M, n + nw, nw))
    G_aug[:, n:, :] = np.sqrt(1.0 - a * a) * np.eye(nw)
    C_aug = np.concatenate([C, np.zeros((M, C.shape[1], nw))], axis=2)
    return A_aug, G_aug, C_aug


def periodic_h2(A: np.ndarray, G: np.ndarray, C: np.ndarray) -> PeriodicH2:
    """The H2 norm of the M-periodic system (A_k, G_k, C_k): A (M,n,n), G (M,n,nw), C (M,nz,n)."""
    A, G, C = (np.asarray(X, dtype=float) for X in (A, G, C))
    M, n, _ = A.shape
    Phi = periodic_product(A)
    rho = spectral_radius(Phi)
    if not rho < 1:
        nz = C.shape[1]
        inf = float("inf")
        return PeriodicH2(inf, np.full(nz, inf), np.full((M + 1, n, n), np.nan), rho, inf, 0.0)
    Q0 = np.zeros((n, n))
    for k in range(M):  # accumulate sum_k Phi_{M,k+1} G_k G_k^T Phi_{M,k+1}^T
        Q0 = A[k] @ Q0 @ A[k].T + G[k] @ G[k].T
    P = np.zeros((M + 1, n, n))
    P[0] = solve_discrete_lyapunov(Phi, Q0)
    P[0] = 0.5 * (P[0] + P[0].T)
    for k in range(M):
        P[k + 1] = A[k] @ P[k] @ A[k].T + G[k] @ G[k].T
    scale = max(float(np.abs(P[0]).max()), 1e-300)
    closure = float(np.abs(P[M] - P[0]).max() / scale)
    P[M] = P[0]
    per_row = np.zeros(C.shape[1])
    for k in range(M):
        per_row += np.einsum("ij,jk,ik->i", C[k], P[k], C[k])
    per_row /= M
    eig_min = min(float(np.linalg.eigvalsh(P[k]).min()) for k in range(M)) / scale
    return PeriodicH2(float(per_row.sum()), per_row, P, rho, closure, eig_min)
