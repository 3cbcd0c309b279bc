"""Stage ``synth``: one H2 and one H-infinity gain from the LMIs of Theorem 3 (eq. 19-20),
each certified a posteriori (vertex norms, every-k norms, periodic closed-loop stability).

Reads ``floquet.h5`` and ``linearize.h5``; writes ``synth.h5`` (DESIGN.md §4). The LMIs carry
the D-term penalty W_v on v (trap 5); W_v = 0 is the paper's exact formulation.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable

import numpy as np

from robustgait.analysis.certify import certify
from robustgait.analysis.jacobians import product
from robustgait.analysis.lmi import Vertex, synthesize
from robustgait.artifacts import Artifact, Group
from robustgait.spec import GaitSpec

NAME = "synth"
UPSTREAM: tuple[str, ...] = ("floquet", "linearize")
NORMS = ("h2", "hinf")


class SynthError(RuntimeError):
    """An LMI solve that is not optimal, or a gain that fails its certificate."""


def W_v_matrix(spec: GaitSpec) -> np.ndarray:
    w = spec.synth.W_v
    return np.diag(np.full(12, float(w)) if isinstance(w, int | float) else np.asarray(w))


def performance_output(spec: GaitSpec, C_bar: np.ndarray, Lambda: np.ndarray) -> np.ndarray:
    """C of the performance output in Floquet coordinates: the paper's C_bar_k = C_k Lambda_k
    (z = r), stacked with the optional rows W_x x~ = W_x Lambda_k x_bar (spec synth.W_x)."""
    w = np.asarray(spec.synth.W_x, dtype=float)
    rows = np.flatnonzero(w > 0)
    if rows.size == 0:
        return C_bar
    P = C_bar.shape[0]
    extra = np.stack([w[rows, None] * Lambda[k][rows] for k in range(P)])
    return np.concatenate([C_bar, extra], axis=1)


def closed_loop_product(A, B, K, Lambda_inv) -> np.ndarray:
    """prod_k (A_k + B_k K Λinv_k), the periodic closed loop with the robust term."""
    P = A.shape[0]
    return product(np.stack([A[k] + B[k] @ K @ Lambda_inv[k] for k in range(P)]))


def run(spec: GaitSpec, upstream: dict[str, Artifact], progress: Callable[[str], None]) -> Group:
    fl, lin = upstream["floquet"], upstream["linearize"]
    P = int(fl.attrs["period"])
    M = lin["A_cl"].shape[0]
    A = np.stack([lin["A_cl"][k % M] for k in range(P)])
    B = np.stack([lin["B"][k % M] for k in range(P)])
    A_bar, B_bar, E_bar, C_bar = fl["A_bar"], fl["B_bar"], fl["E_bar"], fl["C_bar"]
    Lambda_inv = fl["Lambda_inv"]
    vidx = fl["vertices"]
    C_perf = performance_output(spec, C_bar, fl["Lambda"])
    vertices = [Vertex(B_bar[k], E_bar[k], C_perf[k]) for k in vidx]
    W_v = W_v_matrix(spec)
    w_scale = np.asarray(spec.synth.w_scale_N, dtype=float)
    root = Group()
    root.attrs = {"vertices": ",".join(str(int(k)) for k in vidx)}
    for norm in NORMS:
        progress(f"{norm}: solving the LMIs over {len(vertices)} vertices")
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            res = synthesize(norm, A_bar, vertices, W_v, w_scale, solver=spec.synth.solver)
        for w in caught:
            progress(f"warning: {w.message}")
        if res.status != "optimal":
            raise SynthError(
                f"{norm} LMI solve ended '{res.status}', not optimal; scale the problem with "
                "synth.W_v > 0 and synth.w_scale_N, or use more vertices"
            )
        cert = certify(
            norm,
            A_bar,
            vertices,
            B_bar,
            E_bar,
            C_bar,
            A,
            B,
            Lambda_inv,
            res.K,
            res.mu,
            W_v,
            w_scale,
        )
        if not cert.holds:
            raise SynthError(
                f"{norm} gain fails its certificate: a vertex norm^2 "
                f"{cert.max_vertex_norm_sq:.4g} >= mu {res.mu:.4g}; the solve was inaccurate, "
                "raise synth.W_v or rescale w_scale_N"
            )
        for msg in cert.warnings:
            progress(f"warning ({norm}): {msg}")
        cl = np.linalg.eigvals(closed_loop_product(A, B, res.K, Lambda_inv))
        g = Group()
        g.data = {
            "K": res.K,
            "W_v": W_v,
            "W_x": np.asarray(spec.synth.W_x, dtype=float),
            "w_scale": w_scale,
            "vertex_norm_sq": cert.vertex_norm_sq,
            "stagewise_norm_sq": cert.stagewise_norm_sq,
            "closed_loop_multipliers": cl[np.argsort(-np.abs(cl))],
        }
        g.units = {"K": "N per Floquet-coordinate unit", "W_v": "m/N", "w_scale": "N"}
        g.attrs = {
            "mu": res.mu,
            "status": res.status,
            "solve_time_s": res.solve_time_s,
            "lmi_min_eig": res.lmi_min_eig,
            "K_norm": float(np.linalg.norm(res.K, 2)),
            "max_vertex_norm_sq": cert.max_vertex_norm_sq,
            "max_stagewise_norm_sq": float(np.max(cert.stagewise_norm_sq)),
            "stagewise_exceeds_mu": int(np.sum(cert.stagewise_norm_sq >= res.mu)),
            "periodic_spectral_radius": cert.periodic_spectral_radius,
            "periodic_spectral_radius_open": cert.periodic_spectral_radius_open,
            "certificate_holds": cert.holds,
            "warnings": "; ".join(cert.warnings),
            "norm_definition": "||T||^2 from w_hat (w = diag(w_scale) w_hat) to "
            "z = [C_bar x_bar; W_x Lambda x_bar (rows with W_x > 0); W_v v], Floquet coordinates",
        }
        progress(
            f"{norm}: mu {res.mu:.4g}, ||K|| {g.attrs['K_norm']:.3g}, max vertex "
            f"{cert.max_vertex_norm_sq:.4g}, rho {cert.periodic_spectral_radius:.4f} "
            f"(open {cert.periodic_spectral_radius_open:.4f}), {res.solve_time_s:.2f} s"
        )
        root.groups[norm] = g
    return root
