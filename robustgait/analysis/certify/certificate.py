"""The a-posteriori certificate of one gain: vertex norms, every-k norms, periodic stability."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from robustgait.analysis.certify.norms import Norm, stagewise_norms_sq, vertex_norms_sq
from robustgait.analysis.certify.periodic import periodic_spectral_radius


@dataclass(frozen=True)
class Certificate:
    """A-posteriori certificate of one gain (docs/design.md §1.1 "synth", §6.5 synth.h5).

    Attributes
    ----------
    vertex_norm_sq : ndarray (n_H,)
        Squared norm at every vertex, in the order of the vertices.
    stagewise_norm_sq : ndarray (P,)
        Squared norm of the frozen closed loop at every k (``inf`` where unstable).
    max_vertex_norm_sq : float
    mu : float
        The bound claimed by the synthesis (Theorem 3).
    holds : bool
        ``all(vertex_norm_sq < mu)``: the bound of Theorem 3 holds at the vertices, which is
        all the LMIs promise; it is no certificate of the periodic system.
    holds_every_k : bool
        ``all(stagewise_norm_sq < mu)``: the bound also holds for the frozen loop at every k
        (false when the vertices do not cover every sample, trap 6).
    periodic_spectral_radius : float
        ``rho(prod_k (A_k + B_k K Lambda_inv_k))`` with the gain.
    periodic_spectral_radius_open : float
        The same with ``K = 0`` (the nominal MPC).
    stable : bool
        ``periodic_spectral_radius < 1``.
    warnings : tuple of str
        Findings that are reported, not errors (e.g. samples k whose frozen norm exceeds mu).
    """

    vertex_norm_sq: np.ndarray
    stagewise_norm_sq: np.ndarray
    max_vertex_norm_sq: float
    mu: float
    holds: bool
    holds_every_k: bool
    periodic_spectral_radius: float
    periodic_spectral_radius_open: float
    stable: bool
    warnings: tuple[str, ...]


def certify(
    norm: Norm,
    A_bar: np.ndarray,
    vertices: Sequence,
    B_bar: np.ndarray,
    E_bar: np.ndarray,
    C_bar: np.ndarray,
    A: np.ndarray,
    B: np.ndarray,
    Lambda_inv: np.ndarray,
    K: np.ndarray,
    mu: float,
    W_v: np.ndarray,
    w_scale: np.ndarray,
) -> Certificate:
    """Certify a gain: vertex norms, every-k norms and the periodic spectral radius.

    Parameters
    ----------
    norm : {'h2', 'hinf'}
    A_bar, vertices :
        The uncertain LTI system (17) used for the synthesis.
    B_bar, E_bar, C_bar : ndarray
        Stacks over every k (P, m, nu), (P, m, nw), (P, nz, m).
    A, B, Lambda_inv : ndarray
        The periodic system (9) and the Floquet transform, for the monodromy under (22).
    K, mu : gain and claimed bound of Theorem 3.
    W_v, w_scale : performance-output D term and disturbance scaling.

    Returns
    -------
    Certificate
    """
    vn = vertex_norms_sq(norm, A_bar, vertices, K, W_v, w_scale)
    sn = stagewise_norms_sq(norm, A_bar, B_bar, E_bar, C_bar, K, W_v, w_scale)
    rho = periodic_spectral_radius(A, B, K, Lambda_inv)
    rho_open = periodic_spectral_radius(A, B, None, Lambda_inv)
    mu = float(mu)
    holds = bool(vn.size > 0 and np.all(vn < mu))
    msgs: list[str] = []
    if not holds:
        bad = np.flatnonzero(~(vn < mu))
        msgs.append(
            f"{norm}: vertex norm^2 >= mu={mu:.6g} at vertex indices {bad.tolist()} "
            f"(max {np.max(vn):.6g}); the LMI certificate does not hold"
        )
    unstable = np.flatnonzero(~np.isfinite(sn))
    if unstable.size:
        msgs.append(
            f"{norm}: frozen closed loop Abar + Bbar_k K unstable at {unstable.size} of "
            f"{sn.size} samples k={unstable.tolist()} (docs/design.md, trap 11)"
        )
    over = np.flatnonzero(np.isfinite(sn) & (sn >= mu))
    if over.size:
        kw = int(over[np.argmax(sn[over])])
        msgs.append(
            f"{norm}: stagewise norm^2 exceeds mu={mu:.6g} at {over.size} of {sn.size} samples "
            f"(worst k={kw}: {sn[kw]:.6g}); the vertices do not cover every k "
            "(docs/design.md, trap 6)"
        )
    if not rho < 1.0:
        msgs.append(
            f"{norm}: periodic closed loop not stable, rho={rho:.6g} (open loop {rho_open:.6g})"
        )
    return Certificate(
        vertex_norm_sq=vn,
        stagewise_norm_sq=sn,
        max_vertex_norm_sq=float(np.max(vn)) if vn.size else float("nan"),
        mu=mu,
        holds=holds,
        holds_every_k=bool(sn.size > 0 and np.all(np.isfinite(sn) & (sn < mu))),
        periodic_spectral_radius=rho,
        periodic_spectral_radius_open=rho_open,
        stable=bool(rho < 1.0),
        warnings=tuple(msgs),
    )
