"""Orthogonal building blocks of the periodic iterations: positive QR, bases, norms."""

from __future__ import annotations

import numpy as np


def qr_pos(Y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Thin QR with a nonnegative diagonal of ``R`` (unique for full column rank)."""
    Q, R = np.linalg.qr(Y)
    d = np.sign(np.diag(R))
    d[d == 0] = 1.0
    return Q * d, R * d[:, None]


def image_basis(Y: np.ndarray, thr: float) -> np.ndarray:
    """Orthonormal basis of the numerical range of ``Y``: singular values ``> thr``."""
    if Y.shape[1] == 0:
        return Y
    U, s, _ = np.linalg.svd(Y, full_matrices=False)
    return U[:, : int(np.count_nonzero(s > thr))]


def random_orth(n: int, m: int, rng: np.random.Generator) -> np.ndarray:
    """Random ``n × m`` orthonormal starting basis (generic: no structural deficiency)."""
    return qr_pos(rng.standard_normal((n, m)))[0]


def step_norms(A: np.ndarray) -> np.ndarray:
    return np.linalg.norm(A, ord=2, axis=(1, 2))


def norm2(X: np.ndarray) -> float:
    return float(np.linalg.norm(X, 2)) if X.size else 0.0
