"""The records of the LMI synthesis (Theorem 3) and the checks of its input.

A :class:`Vertex` is one vertex ``H^l`` of the polytope (16) in physical units; a
:class:`SynthesisResult` is what :func:`robustgait.analysis.lmi.synthesize` returns.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from robustgait.analysis.certify.norms import Norm
from robustgait.errors import UserError

__all__ = ["LMIError", "Norm", "SynthesisResult", "Vertex"]


class LMIError(UserError, RuntimeError):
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
        physical units (docs/design.md §6.5); ``inf`` if no solution was returned.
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


def as_array(name: str, a, ndim: int) -> np.ndarray:
    try:
        arr = np.asarray(a, dtype=float)
    except (TypeError, ValueError) as exc:
        raise LMIError(f"{name} is not a real array: {exc}") from exc
    if arr.ndim != ndim:
        raise LMIError(f"{name} must have {ndim} dimensions, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise LMIError(f"{name} has non-finite entries")
    return arr


def validate_inputs(A_bar, vertices, W_v, w_scale):
    A = as_array("A_bar", A_bar, 2)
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
        Bs.append(as_array(f"vertex {i} B_bar", B, 2))
        Es.append(as_array(f"vertex {i} E_bar", E, 2))
        Cs.append(as_array(f"vertex {i} C_bar", C, 2))
    nu, nw, nz = Bs[0].shape[1], Es[0].shape[1], Cs[0].shape[0]
    for i, (B, E, C) in enumerate(zip(Bs, Es, Cs, strict=True)):
        if B.shape != (m, nu) or E.shape != (m, nw) or C.shape != (nz, m):
            raise LMIError(
                f"vertex {i}: shapes B {B.shape}, E {E.shape}, C {C.shape} do not match "
                f"(m, nu)=({m}, {nu}), (m, nw)=({m}, {nw}), (nz, m)=({nz}, {m})"
            )
    if nw == 0:
        raise LMIError("the disturbance has no channels (nw = 0)")
    Wv = as_array("W_v", W_v, 2)
    if Wv.shape[1] != nu:
        raise LMIError(f"W_v must have nu={nu} columns, got {Wv.shape}")
    w = as_array("w_scale", np.reshape(w_scale, -1), 1)
    if w.shape != (nw,) or np.any(w <= 0):
        raise LMIError(f"w_scale must be ({nw},) and positive, got {w}")
    return A, np.array(Bs), np.array(Es), np.array(Cs), Wv, w


def compress_rows(W: np.ndarray) -> np.ndarray:
    """Rows ``S_r V_r^T`` with ``W^T W = (S_r V_r^T)^T (S_r V_r^T)``.

    The norms of T only depend on ``z^T z``, so the D term can be replaced by its nonzero
    singular directions (fewer rows in the LMIs, and none when ``W_v = 0``).
    """
    if W.size == 0:
        return np.zeros((0, W.shape[1]))
    _, s, Vt = np.linalg.svd(W, full_matrices=False)
    keep = s > max(W.shape) * np.finfo(float).eps * (s[0] if s.size else 0.0)
    return s[keep, None] * Vt[keep]
