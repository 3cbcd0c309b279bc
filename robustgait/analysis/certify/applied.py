"""The robust law as applied (masks, stance legs): its linear gains and its periodic stability.

A mask or a stance selection changes the controller the LMIs certified (``docs/design.md``
§3 trap 23); these functions read the linear map off the law itself, so the certificate is
for the law exactly as it is applied.
"""

from __future__ import annotations

import numpy as np

from robustgait.analysis.certify.periodic import applied_periodic_spectral_radius
from robustgait.control.robust_law import RobustLaw
from robustgait.model.invariance import generators

__all__ = ["applied_gains", "applied_spectral_radius"]


def applied_gains(law: RobustLaw) -> np.ndarray:
    """G_k (M, 12, n): the linear map from z - z*_k to the term the law applies at sample k,
    read off the law itself (masks and stance legs included, the size limit excluded: it is
    the law's linear region)."""
    M, n = law.M, law.n
    G = np.zeros((M, 12, n))
    eye = np.eye(n)
    for k in range(M):
        stance = np.repeat(law.contact[k], 3)[:, None]
        G[k] = stance * np.stack([law.raw(k, law.Z_star[k] + eye[j]) for j in range(n)], axis=1)
    return G


def applied_spectral_radius(law: RobustLaw, A: np.ndarray, B: np.ndarray, invariant: bool) -> float:
    """rho of prod_k (A_k + B_k G_k) for the law as applied (A, B from ``linearize.h5``); for a
    translation-invariant loop the two neutral translation multipliers are quotiented out."""
    T = generators(law.n) if invariant else None
    return applied_periodic_spectral_radius(A, B, applied_gains(law), T)
