"""Stage ``floquet``: the discrete Floquet transform (Theorem 2) and the polytope (eq. 14-16).

Reads ``linearize.h5``; writes ``floquet.h5`` (docs/design.md §6). The transform works on the slow
invariant subspace (trap 3, 10): multipliers below ``floquet.fast_threshold`` per period are
split off, so Ā is real and the Λ recursion is well conditioned.

With a re-anchored MPC (``mpc.position_reference = "reanchored"``) the linearization is first
reduced by the translation symmetry (:mod:`robustgait.model.invariance`): the transform then
works in the translation-invariant coordinates ``zeta = S z`` (no absolute COM position, the
footholds relative to the COM), ``S`` is stored, and every downstream quantity (Λ, the gains,
their certificates, the robust law) lives in those coordinates. The reduction is exact; its
symmetry defect ``max_k ||A_k T - T||`` is checked and stored.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from robustgait.analysis.floquet import FloquetError, floquet_transform, monodromy, rank_profile
from robustgait.analysis.polytope import h_norms, transform_io
from robustgait.artifacts import Artifact, Group
from robustgait.model import invariance
from robustgait.spec import GaitSpec

NAME = "floquet"
UPSTREAM: tuple[str, ...] = ("linearize",)

RECURSION_TOL = 1e-8  # max_k ||Λinv_{k+1} A_k Λ_k − Ā|| / ||Ā||
PERIODICITY_TOL = 1e-8  # ||Λ_M − Λ_0||
MAX_COND_LAMBDA = 1e3  # conditioning of the change of coordinates


def law_coordinates(spec: GaitSpec, lin: Artifact):
    """The linearization in the robust law's coordinates (:func:`invariance.law_coordinates`)."""
    try:
        return invariance.law_coordinates(
            spec.mpc.position_reference == "reanchored", lin["A_cl"], lin["B"], lin["E"], lin["C"]
        )
    except ValueError as exc:
        raise FloquetError(
            f"{exc}; re-run `robustgait linearize` with this spec (mpc.position_reference)"
        ) from None


def run(spec: GaitSpec, upstream: dict[str, Artifact], progress: Callable[[str], None]) -> Group:
    lin = upstream["linearize"]
    A, B, E, C, S, defect = law_coordinates(spec, lin)
    res = floquet_transform(A, fast_threshold=spec.floquet.fast_threshold)
    checks = (
        (res.recursion_residual, RECURSION_TOL, "recursion residual"),
        (res.periodicity_error, PERIODICITY_TOL, "||Lambda_M - Lambda_0||"),
        (res.max_cond_Lambda, MAX_COND_LAMBDA, "max cond(Lambda_k)"),
    )
    for value, tol, what in checks:
        if not value <= tol:
            raise FloquetError(
                f"Floquet transform not accurate: {what} = {value:.1e} > {tol:.0e}; change "
                "floquet.fast_threshold (the slow/fast split) or re-linearize"
            )
    B_bar, E_bar, C_bar = transform_io(res, B, E, C)
    H = h_norms(B_bar, E_bar, C_bar)
    vertices = np.array(spec.vertex_indices(), dtype=int)
    g = Group()
    g.data = {
        "monodromy": monodromy(A),
        "multipliers": res.multipliers,
        "log10_abs_multipliers": res.log10_abs_multipliers,
        "A_bar": res.A_bar,
        "Lambda": res.Lambda,
        "Lambda_inv": res.Lambda_inv,
        "B_bar": B_bar,
        "E_bar": E_bar,
        "C_bar": C_bar,
        "H_norm": H,
        "vertices": vertices,
        "rank_profile": rank_profile(A),
        "S": S,
    }
    g.attrs = {
        "n": A.shape[1],
        "n_linearized": S.shape[1],
        "coordinates": "translation_invariant" if S.shape[0] < S.shape[1] else "full",
        "symmetry_defect": defect,
        "m": res.m,
        "period": res.period,
        "period_doubled": res.period_doubled,
        "real_root": res.real_root,
        "recursion_residual": res.recursion_residual,
        "Lambda_periodicity_err": res.periodicity_error,
        "root_residual": res.root_residual,
        "max_cond_Lambda": res.max_cond_Lambda,
        "decoupling": res.decoupling,
        "fast_threshold": spec.floquet.fast_threshold,
        "H_norm_ratio": float(H.max() / H.min()),
        "monodromy_note": "plain product, for reference only: its tiny eigenvalues are noise",
    }
    if S.shape[0] < S.shape[1]:
        progress(
            f"reduced by the translation symmetry: n {S.shape[1]} -> {S.shape[0]}, "
            f"defect {defect:.1e}"
        )
    progress(
        f"m = {res.m} of n = {A.shape[1]}, real root: {res.real_root}, recursion "
        f"{res.recursion_residual:.1e}, ||Lambda_M - Lambda_0|| {res.periodicity_error:.1e}, "
        f"max cond {res.max_cond_Lambda:.1f}"
    )
    return g
