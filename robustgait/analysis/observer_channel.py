"""The certified periodic H2 norm of the normal MPC with a disturbance observer (controller
``observer``, :mod:`robustgait.control.disturbance_observer`): the correction inside the MPC's
prediction.

On the template the observer's residual is exactly the last sample's horizontal force, so its
estimate obeys ``w_hat_{k+1} = (1 - L) w_hat_k + L w_xy,k`` (the filter of the observer's
module text). On the orbit (no active inequality, Assumption 2) the MPC's first input answers
the predicted force linearly, ``u_k = pi(k, z_k) + (J_k + c F_k) w_hat_k``, with J_k the
complex-step Jacobian through the KKT system
(:func:`robustgait.analysis.jacobians.disturbance_jacobians`) and F_k the feedforward share c
split over the stance legs (:meth:`~robustgait.control.robust_law.RobustLaw.observer_force`).
With the force shaped as in the tune stage's norm (state ``[z; w]``, w = diag(w_scale) w_n),
the exact linearization (eq. 9) becomes the periodic system

.. math::
    \\begin{bmatrix} z \\\\ w_n \\\\ \\hat w \\end{bmatrix}_{k+1} =
    \\begin{bmatrix} A_k & G_k & B_k (J_k + c F_k) \\\\ 0 & a I & 0 \\\\
                     0 & L\\,\\mathrm{diag}(w_{scale,xy})\\,[I\\;0] & (1 - L) I \\end{bmatrix}
    \\begin{bmatrix} z \\\\ w_n \\\\ \\hat w \\end{bmatrix}_k
    + \\begin{bmatrix} 0 \\\\ \\sqrt{1-a^2}\\, I \\\\ 0 \\end{bmatrix} \\xi_k ,
    \\qquad y_k = C_k z_k + D_k (J_k + c F_k) \\hat w_k ,

whose H2 norm (:func:`~robustgait.analysis.certify.periodic_h2.periodic_h2`, certified a
posteriori) is the same survival norm as ``h2_periodic``'s, so the channels compare on one
number. The filter gain L and the share c are not in the LMIs; :func:`observer_design` grids
them, the search being two bounded numbers whose whole trade-off is worth recording.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robustgait.analysis.certify.periodic_h2 import PeriodicH2, periodic_h2, shaped

#: The grid :func:`observer_design` evaluates: filter gains L and feedforward shares c.
GAINS = (0.05, 0.1, 0.2, 0.5, 1.0)
FEEDFORWARDS = (0.0, 0.25, 0.5, 0.75, 1.0)


def feedforward_split(contact: np.ndarray) -> np.ndarray:
    """F (M, 12, 2): -w_xy split equally over the stance legs of each sample (the observer's
    feedforward at share 1), as ``RobustLaw.observer_force`` applies it."""
    contact = np.asarray(contact, dtype=bool)
    F = np.zeros((contact.shape[0], 12, 2))
    for k, legs in enumerate(contact):
        for leg in np.flatnonzero(legs):
            F[k, 3 * leg : 3 * leg + 2] = -np.eye(2) / max(int(legs.sum()), 1)
    return F


def observer_loop(
    A: np.ndarray,
    B: np.ndarray,
    G: np.ndarray,
    C: np.ndarray,
    D: np.ndarray,
    J: np.ndarray,
    F: np.ndarray,
    gain: float,
    feedforward: float,
    scale_xy: np.ndarray,
    a: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A, G, C) of the module text's periodic system: A (M,n,n), B (M,n,12), G (M,n,3)
    = E diag(w_scale), C (M,nz,n), D (M,nz,12), J and F (M,12,2), scale_xy (2,) in N."""
    Fa, Ga, Ca = shaped(A, G, C, a)
    M, n, nw = A.shape[0], A.shape[1], G.shape[2]
    N = Fa.shape[1]
    to_u = J + feedforward * F
    A_o = np.zeros((M, N + 2, N + 2))
    A_o[:, :N, :N] = Fa
    A_o[:, :n, N:] = np.einsum("kij,kjl->kil", B, to_u)
    A_o[:, N:, n : n + 2] = gain * np.diag(np.asarray(scale_xy, dtype=float))
    A_o[:, N:, N:] = (1.0 - gain) * np.eye(2)
    G_o = np.concatenate([Ga, np.zeros((M, 2, nw))], axis=1)
    C_o = np.concatenate([Ca, np.einsum("kij,kjl->kil", D, to_u)], axis=2)
    return A_o, G_o, C_o


@dataclass(frozen=True)
class ObserverDesign:
    gains: np.ndarray  # (nL,) the grid's filter gains L
    feedforwards: np.ndarray  # (nc,) the grid's shares c
    norms: np.ndarray  # (nL, nc) the certified survival norm (inf where not certified)
    gain: float  # the best L
    feedforward: float  # the best c
    h2: PeriodicH2  # of the best


def observer_design(
    A, B, G, C, D, J, F, scale_xy, a, gains=GAINS, feedforwards=FEEDFORWARDS
) -> ObserverDesign:
    """The certified survival norm of the observer's loop on the grid of (L, c) and the least
    of them (a grid point whose certificate fails counts as infinite)."""
    norms = np.full((len(gains), len(feedforwards)), np.inf)
    best: tuple[float, int, int, PeriodicH2] | None = None
    for i, L in enumerate(gains):
        for j, c in enumerate(feedforwards):
            h2 = periodic_h2(*observer_loop(A, B, G, C, D, J, F, L, c, scale_xy, a))
            if not h2.certified:
                continue
            norms[i, j] = np.sqrt(h2.norm_sq)
            if best is None or norms[i, j] < best[0]:
                best = (norms[i, j], i, j, h2)
    if best is None:
        raise ValueError("no observer design on the grid has a certified periodic H2 norm")
    _, i, j, h2 = best
    return ObserverDesign(
        np.asarray(gains, float), np.asarray(feedforwards, float), norms,
        float(gains[i]), float(feedforwards[j]), h2,
    )  # fmt: skip
