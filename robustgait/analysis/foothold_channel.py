"""The foothold as a second synthesized input: a touchdown offset added to Raibert's rule.

In the template (:class:`~robustgait.sim.template.TemplateLoop`) the stance footholds are
chosen at each touchdown from the state one plant step after sample ``k_td`` (the sample with
``k_td + 1`` a touchdown). An offset ``dp`` (x, y of the landing pair, front leg first, 4
numbers) added to that choice enters the exact linearization (eq. 9) as one more input:

.. math:: z_{k+1} = A_k z_k + B_k v_k + B^p_k dp_k + E_k w_k, \\qquad
          B^p_k = [0_{12 \\times 4}; I_4]  \\text{ if } k + 1 \\text{ is a touchdown, else } 0,

since the offset moves the new footholds and nothing else (checked against complex steps of the
loop in the tests). The law keeps the form of eq. (22): ``dp_k = K_p Lambda_inv_k dz_k`` beside
``v_k = K_v Lambda_inv_k dz_k``, one constant gain in the Floquet coordinates of Theorem 2, and
(K_v; K_p) minimizes the certified periodic H2 norm of the tune stage's survival output
(:mod:`robustgait.analysis.periodic_gain`). The output's reach rows (stance foothold - hip)
price the offset: a foothold moved away from the hip costs reach for the whole stance.

The A1's swing leg cannot wait for ``k_td``: it re-plans its touchdown point at every MPC
sample (``sim/layered/swing_legs.py``). :func:`touchdown_predictor` therefore gives the gain
from the error at any sample j of a swing to the offset its linear closed loop predicts at
``k_td``: ``G_j = K_p Lambda_inv_{k_td} Phi_cl(k_td, j)``, with ``G_{k_td} = K_p Lambda_inv_{k_td}``
(the template's law) and ``Phi_cl`` the product of ``A_k + B_k K_v Lambda_inv_k``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from robustgait.analysis.periodic_gain import PeriodicGain, law_term, periodic_h2_gain
from robustgait.model import invariance
from robustgait.model.srb import NU, NX

FootholdCoordinates = Literal["invariant", "floquet"]

N_OFFSET = 4  # (x, y) of the landing pair's front and rear foot
OFFSET_UNIT_M = 0.05  # the offset's unit in the search (foothold_design)


def touchdown_input(M: int, half: int, S: np.ndarray | None = None) -> np.ndarray:
    """B^p (M, n_law, 4) of the module docstring in the augmented state (n = 16), mapped to the
    law's coordinates by S (n_law, 16) when given."""
    Bp = np.zeros((M, NX + N_OFFSET, N_OFFSET))
    for k in range(M):
        if (k + 1) % half == 0:
            Bp[k, NX:, :] = np.eye(N_OFFSET)
    return Bp if S is None else np.einsum("ij,kjl->kil", S, Bp)


def offset_rows(
    C: np.ndarray, D: np.ndarray, half: int, budget: float
) -> tuple[np.ndarray, np.ndarray]:
    """The output (C, D) with four rows more: the offset over its rms ``budget`` (Bryson's
    rule), at the samples where it is chosen, weighted by sqrt(half) so that an offset chosen
    once per step counts as much as a row held for the whole step (the norm averages over k).
    D's last four columns are the offset's."""
    M, nz, nu = D.shape
    D_off = np.zeros((M, N_OFFSET, nu))
    for k in range(M):
        if (k + 1) % half == 0:
            D_off[k, :, nu - N_OFFSET :] = np.sqrt(half) / budget * np.eye(N_OFFSET)
    C_off = np.zeros((M, N_OFFSET, C.shape[2]))
    return np.concatenate([C, C_off], axis=1), np.concatenate([D, D_off], axis=1)


def touchdown_sample(j: int, half: int) -> int:
    """k_td of the swing that sample j belongs to: the last sample before its touchdown."""
    return (j // half) * half + half - 1


def touchdown_predictor(
    A: np.ndarray, B: np.ndarray, K_v: np.ndarray, K_p: np.ndarray, Lambda_inv: np.ndarray,
    half: int,
) -> np.ndarray:  # fmt: skip
    """G (M, 4, n_law): offset predicted at k_td from the error at sample j (module
    docstring), by the backward recursion G_{k_td} = K_p Li_{k_td}, G_j = G_{j+1} A_cl_j."""
    M = A.shape[0]
    Li = np.asarray(Lambda_inv)[:M]
    G = np.zeros((M, K_p.shape[0], A.shape[1]))
    for j in range(M - 1, -1, -1):
        kt = touchdown_sample(j, half)
        if j == kt:
            G[j] = K_p @ Li[j]
        else:
            G[j] = G[j + 1] @ (A[j] + B[j] @ K_v @ Li[j])
    return G


@dataclass(frozen=True)
class FootholdDesign:
    """(K_v; K_p) of least periodic H2 norm and the A1's predictor table."""

    K_v: np.ndarray  # (12, m) force term, as in eq. (22)
    K_p: np.ndarray  # (4, m) on the Floquet coordinates, or (4, 14) on the invariant ones (m/unit)
    predictor: np.ndarray  # (M, 4, n_law): the offset from the error at each sample
    gain: PeriodicGain  # the joint design (the offset's columns in units of offset_unit_m)


def foothold_design(
    A: np.ndarray,
    B: np.ndarray,
    G_w: np.ndarray,
    C: np.ndarray,
    D: np.ndarray,
    Lambda_inv: np.ndarray,
    a: float,
    half: int,
    S: np.ndarray,
    coordinates: FootholdCoordinates = "invariant",
    offset_budget_m: float | None = None,
    offset_unit_m: float = OFFSET_UNIT_M,
) -> FootholdDesign:
    """The joint force and foothold correction of least periodic H2 norm (module docstring):
    A (M, n, n), B (M, n, 12), G_w = E diag(w_scale), C (M, nz, n), D (M, nz, 12) as for
    :func:`~robustgait.analysis.periodic_gain.periodic_h2_gain`, in the law's coordinates
    (S, n_law x 16, maps the augmented state to them).

    ``coordinates``: ``"floquet"`` gives the offset the form of eq. (22), K_p Lambda_inv_k dz,
    and the A1 its touchdown predictor; ``"invariant"`` makes it see only the
    translation-invariant coordinates (:func:`invariant_map`), K_p L dz, at every re-plan (no
    prediction, as Raibert's rule uses the current velocity), a structured design
    (``mask``). With ``offset_budget_m`` the output gets the offset rows of
    :func:`offset_rows`; without, only the reach rows price the offset, through the state.

    The search runs with the offset in units of ``offset_unit_m``: in metres, one unit of the
    offset moves the loop about twenty times as far as one newton of v, and L-BFGS-B's first
    step along that gradient leaves the stable set (the search then ends at K = 0)."""
    M = A.shape[0]
    Li = np.asarray(Lambda_inv)[:M]
    m = Li.shape[1]
    Bp = touchdown_input(M, half, S) * offset_unit_m
    B_aug = np.concatenate([B, Bp], axis=2)
    D_aug = np.concatenate([D, np.zeros((*D.shape[:2], N_OFFSET))], axis=2)
    if offset_budget_m is not None:
        C, D_aug = offset_rows(C, D_aug, half, offset_budget_m / offset_unit_m)
    if coordinates == "floquet":
        gain = periodic_h2_gain(A, B_aug, G_w, C, D_aug, Li, a)
        K_v, K_p = gain.K[:NU], gain.K[NU:] * offset_unit_m
        return FootholdDesign(K_v, K_p, touchdown_predictor(A, B, K_v, K_p, Li, half), gain)
    L = invariant_map(S)
    stacked = np.concatenate([Li, np.broadcast_to(L, (M, *L.shape))], axis=1)
    mask = np.zeros((NU + N_OFFSET, m + L.shape[0]), dtype=bool)
    mask[:NU, :m] = mask[NU:, m:] = True
    gain = periodic_h2_gain(A, B_aug, G_w, C, D_aug, stacked, a, mask=mask)
    K_v, K_p = gain.K[:NU, :m], gain.K[NU:, m:] * offset_unit_m
    predictor = np.broadcast_to(K_p @ L, (M, N_OFFSET, L.shape[1])).copy()
    return FootholdDesign(K_v, K_p, predictor, gain)


def invariant_map(S: np.ndarray) -> np.ndarray:
    """L (14, n_law): the translation-invariant coordinates zeta of
    :mod:`robustgait.model.invariance` from the law's coordinates (the identity when the law
    already acts on them)."""
    n_law, n = S.shape
    return np.eye(n_law) if n_law < n else invariance.selection(n)


def applied_loop(
    A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, Lambda_inv: np.ndarray,
    fd: FootholdDesign, half: int, S: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """(A_k + B_k K_v Lambda_inv_k + B^p_k predictor_k, C_k + D_k K_v Lambda_inv_k): the loop
    the template runs with the design, to the output without the offset rows."""
    M = A.shape[0]
    Li = np.asarray(Lambda_inv)[:M]
    F = A + law_term(B, fd.K_v, Li)
    F = F + np.einsum("kij,kjl->kil", touchdown_input(M, half, S), fd.predictor)
    return F, C + law_term(D, fd.K_v, Li)
