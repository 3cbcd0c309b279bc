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
    \\begin{bmatrix} z \\\\ \\hat w \\\\ w_n \\end{bmatrix}_{k+1} =
    \\begin{bmatrix} A_k & B_k (J_k + c F_k) & G_k \\\\
                     0 & (1 - L) I & L\\,\\mathrm{diag}(w_{scale,xy})\\,[I\\;0] \\\\
                     0 & 0 & a I \\end{bmatrix}
    \\begin{bmatrix} z \\\\ \\hat w \\\\ w_n \\end{bmatrix}_k
    + \\begin{bmatrix} 0 \\\\ 0 \\\\ \\sqrt{1-a^2}\\, I \\end{bmatrix} \\xi_k ,
    \\qquad y_k = C_k z_k + D_k (J_k + c F_k) \\hat w_k ,

whose H2 norm (:func:`~robustgait.analysis.certify.periodic_h2.periodic_h2`, certified a
posteriori) is the same survival norm as ``h2_periodic``'s, so the channels compare on one
number. The filter gain L and the share c are not in the LMIs; :func:`observer_design` grids
them, the search being two bounded numbers whose whole trade-off is worth recording.

On that loop a force term v = K Lambda_inv_k dz can be designed as ``h2_periodic`` is on the
normal MPC (:func:`observer_force_gain`): the correction redesigned on top of the observer.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from robustgait.analysis.certify.periodic_h2 import PeriodicH2, periodic_h2, shaped
from robustgait.analysis.periodic_gain import PeriodicGain, periodic_h2_gain
from robustgait.control.disturbance_observer import stance_split

#: The grid :func:`observer_design` evaluates: filter gains L and feedforward shares c.
GAINS = (0.05, 0.1, 0.2, 0.5, 1.0)
FEEDFORWARDS = (0.0, 0.25, 0.5, 0.75, 1.0)


def feedforward_split(contact: np.ndarray) -> np.ndarray:
    """F (M, 12, 2): -w_xy split equally over the stance legs of each sample (the observer's
    feedforward at share 1), as ``RobustLaw.observer_force`` applies it."""
    return np.stack([stance_split(legs) for legs in np.asarray(contact, dtype=bool)])


class ObserverPlant(NamedTuple):
    """The observer's loop before the force's shaping: state ``[z; w_hat]`` driven by the
    shaped force ``w_n``, with the law's input ``B`` padded (the estimate takes no v)."""

    A: np.ndarray  # (M, n+2, n+2)
    B: np.ndarray  # (M, n+2, 12)
    G: np.ndarray  # (M, n+2, nw)
    C: np.ndarray  # (M, nz, n+2)


def observer_plant(A, B, G, C, D, J, F, gain: float, feedforward: float, scale_xy) -> ObserverPlant:
    """The module text's system with w_n as its input: z_{k+1} = A_k z + B_k (J_k + c F_k) w_hat
    + G_k w_n, w_hat_{k+1} = (1 - L) w_hat + L diag(scale_xy) [I 0] w_n, y = C z + D (J + c F)
    w_hat. Shapes as in :func:`observer_loop`."""
    M, n, nw = A.shape[0], A.shape[1], G.shape[2]
    to_u = J + feedforward * F
    A_p = np.zeros((M, n + 2, n + 2))
    A_p[:, :n, :n] = A
    A_p[:, :n, n:] = np.einsum("kij,kjl->kil", B, to_u)
    A_p[:, n:, n:] = (1.0 - gain) * np.eye(2)
    G_p = np.concatenate([G, np.zeros((M, 2, nw))], axis=1)
    G_p[:, n:, 0:2] = gain * np.diag(np.asarray(scale_xy, dtype=float))
    B_p = np.concatenate([B, np.zeros((M, 2, B.shape[2]))], axis=1)
    C_p = np.concatenate([C, np.einsum("kij,kjl->kil", D, to_u)], axis=2)
    return ObserverPlant(A_p, B_p, G_p, C_p)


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
    """(A, G, C) of the module text's periodic system, state ``[z; w_hat; w_n]``: A (M,n,n),
    B (M,n,12), G (M,n,3) = E diag(w_scale), C (M,nz,n), D (M,nz,12), J and F (M,12,2),
    scale_xy (2,) in N. It is :func:`observer_plant` with the force shaped."""
    p = observer_plant(A, B, G, C, D, J, F, gain, feedforward, scale_xy)
    return shaped(p.A, p.G, p.C, a)


def observer_force_gain(
    A, B, G, C, D, J, F, Lambda_inv, gain: float, feedforward: float, scale_xy, a: float,
    maxiter: int = 300,
) -> PeriodicGain:
    """The force term v = K Lambda_inv_k dz of least certified periodic H2 norm on the loop
    with the observer (controller ``h2_observer``): :func:`~robustgait.analysis.periodic_gain.
    periodic_h2_gain` on :func:`observer_plant`, K seeing the law's error only."""
    p = observer_plant(A, B, G, C, D, J, F, gain, feedforward, scale_xy)
    M = A.shape[0]
    Li = np.asarray(Lambda_inv)[:M]
    Li_p = np.concatenate([Li, np.zeros((M, Li.shape[1], 2))], axis=2)
    return periodic_h2_gain(p.A, p.B, p.G, p.C, D, Li_p, a, maxiter)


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
