"""Stage ``synth``: one H2 and one H-infinity gain from the LMIs of Theorem 3 (eq. 19-20),
each certified a posteriori (vertex norms, every-k norms, periodic closed-loop stability).

Reads ``floquet.h5`` and ``linearize.h5``; writes ``synth.h5`` (docs/design.md §6). The LMIs carry
the D-term penalty W_v on v (trap 5); W_v = 0 is the paper's exact formulation.

Everything is computed in the coordinates the robust law acts on (``floquet.h5`` ``S``): the
full linearized state, or the translation-invariant coordinates of a re-anchored MPC, so every
certified number describes the law as applied, ``v = K Λinv_k S (z - z*_k)`` (trap 23): the
vertex norms, the every-k norms (with the same output z as mu, trap 24) and the periodic
spectral radius of ``prod_k (A_k + B_k K Λinv_k)`` on the reduced system, which is exactly
the applied loop (the two translation multipliers of the full state are 1 by symmetry).

With ``synth.sector_min < 1`` each vertex is doubled with ``sector_min * B_bar``: the bound
then holds for every constant scaling of v in [sector_min, 1], the form the size limit
``validate.v_max_N`` takes (direction kept, size scaled). The D term is not scaled at the
extra vertices, so there the output penalises the unscaled K x: conservative.

One norm's trouble does not cost the other (trap 25): a solve that ends other than 'optimal'
is kept, and labelled, when its a-posteriori certificate holds (every vertex below mu, the
LMI blocks positive definite at the returned point); otherwise it is retried with the other
SDP solver, and only a norm that still fails is an error.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from typing import NamedTuple

import numpy as np

from robustgait.analysis.certify import certify, closed_loop_multipliers
from robustgait.analysis.certify.periodic_h2 import PeriodicH2, periodic_h2, shaped
from robustgait.analysis.foothold_channel import FootholdDesign, applied_loop, foothold_design
from robustgait.analysis.jacobians import (
    disturbance_jacobians,
    input_jacobians,
    reference_jacobians,
)
from robustgait.analysis.lmi import SynthesisResult, synthesize
from robustgait.analysis.lmi.synthesize import INACCURATE_WARNING
from robustgait.analysis.observer_channel import (
    ObserverDesign,
    feedforward_split,
    observer_design,
    observer_force_gain,
)
from robustgait.analysis.periodic_gain import PeriodicGain, law_term, periodic_h2_gain
from robustgait.analysis.polytope import input_weight, performance_output, polytope_vertices
from robustgait.analysis.tune import survival_output
from robustgait.analysis.tune.output import force_selection
from robustgait.analysis.velocity_channel import velocity_design
from robustgait.artifacts import Artifact, Group
from robustgait.assemble import template_loop, tune_norm
from robustgait.errors import UserError
from robustgait.model import invariance
from robustgait.model.srb import NX
from robustgait.spec import GaitSpec

NAME = "synth"
UPSTREAM: tuple[str, ...] = ("floquet", "linearize", "gait")
NORMS = ("h2", "hinf")
SOLVERS = ("CLARABEL", "SCS")


class SynthError(UserError, RuntimeError):
    """An LMI solve that is not optimal, or a gain that fails its certificate."""


def _first_solves(spec, A_bar, vertices, W_v, w_scale, progress) -> dict[str, SynthesisResult]:
    """Every norm's LMIs with ``synth.solver``, solved at once in one thread each: the SDP
    solver releases the GIL, so two solves take about half the wall time of one after the
    other. The warnings of both are recorded here, in the calling thread (``catch_warnings``
    is not thread-safe, so the threads use none), and reported."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        warnings.filterwarnings("ignore", message=INACCURATE_WARNING)
        warnings.filterwarnings("ignore", module=r"scipy\.")  # the scaling's DARE (lmi.scaling)
        with ThreadPoolExecutor(len(NORMS)) as pool:
            futures = {
                norm: pool.submit(synthesize, norm, A_bar, vertices, W_v, w_scale,
                                  solver=spec.synth.solver, quiet_solver=False)  # fmt: skip
                for norm in NORMS
            }
            results = {norm: f.result() for norm, f in futures.items()}
    for w in caught:
        progress(f"warning: {w.message}")
    return results


def _solve_certified(norm, spec, A_bar, vertices, W_v, w_scale, certify_fn, progress, first_res):
    """Certify one norm's solve ``first_res`` (with ``synth.solver``), retrying with the other
    SDP solver (trap 25)."""
    first = spec.synth.solver
    tried: list[str] = []
    for solver in (first, *[s for s in SOLVERS if s != first]):
        if solver == first:
            res = first_res
        else:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                res = synthesize(norm, A_bar, vertices, W_v, w_scale, solver=solver)
            for w in caught:
                progress(f"warning: {w.message}")
        if not np.all(np.isfinite(res.K)):
            tried.append(f"{solver}: {res.status}")
            continue
        cert = certify_fn(res)
        certified = bool(res.scaling.get("certified", False)) and cert.holds
        if res.status == "optimal" and cert.holds:
            return res, cert, res.status
        if certified:
            label = f"{res.status} (certified a posteriori)"
            progress(f"{norm}: {solver} ended '{res.status}'; its certificate holds, kept")
            return res, cert, label
        tried.append(f"{solver}: {res.status}, certificate {'holds' if cert.holds else 'fails'}")
    raise SynthError(
        f"{norm} LMI solve failed ({'; '.join(tried)}); scale the problem with synth.W_v > 0 "
        "and synth.w_scale_N, or use more vertices"
    )


class LawChannels(NamedTuple):
    """The survival output in the law's coordinates and how each correction channel enters
    the MPC's first input on the orbit (:func:`survival_law_output`)."""

    C: np.ndarray  # (M, 15, n_law) the tune stage's survival output
    D: np.ndarray  # (M, 15, 12) how a change of the first input adds to its force rows
    J_ref: np.ndarray  # (M, 12, 2) d u / d dv, a change of the tracked velocity
    J_w: np.ndarray  # (M, 12, 2) d u / d w_hat_xy, a force the prediction holds
    F_ff: np.ndarray  # (M, 12, 2) the observer's feedforward at share 1


def survival_law_output(spec: GaitSpec, gait: Artifact, S: np.ndarray) -> LawChannels:
    """C_k of the tune stage's survival output (velocity, attitude, foothold-to-hip reach and
    the MPC's stance forces, each in its ``[tune]`` budget) in the law's coordinates, D_k: how
    the robust term v adds to the force rows, and the Jacobians of the MPC's first input with
    respect to its tracked velocity and to a predicted force (:class:`LawChannels`)."""
    Z = gait["z_aug"]
    loop = template_loop(spec)
    qps = [loop.mpc.solve(k, Z[k, :NX], Z[k, NX:].reshape(2, 2)).qp for k in range(loop.M)]
    legs = [loop.sched.stance_legs(k) for k in range(loop.M)]
    hips = np.asarray(spec.robot.hip_offsets_m, dtype=float)[:, 0:2]
    budgets = tune_norm(spec).budgets
    C = survival_output(Z, legs, hips, budgets, input_jacobians(loop, Z, qps))
    if S.shape[0] < S.shape[1]:
        C = C @ invariance.lift(S.shape[1])
    contact = np.array([loop.sched.contact(k) for k in range(loop.M)])
    return LawChannels(
        C, force_selection(legs, budgets), reference_jacobians(loop, Z, qps),
        disturbance_jacobians(loop, Z, qps), feedforward_split(contact),
    )  # fmt: skip


def survival_bar(C: np.ndarray, Lambda: np.ndarray) -> np.ndarray:
    """C_bar_k = C_k Lambda_k: ``synth.output = "survival"`` designs the correction for what
    the A1 runs out of."""
    M = C.shape[0]
    return np.stack([C[k % M] @ Lambda[k] for k in range(Lambda.shape[0] - 1)])


def survival_disturbance(spec: GaitSpec, E: np.ndarray) -> tuple[np.ndarray, float]:
    """G = E diag(w_scale) and the force filter's pole a of the tune stage's norm (§7)."""
    norm = tune_norm(spec)
    return E * np.asarray(norm.w_scale_N)[None, None, :], norm.correlation


def observer_disturbance(spec: GaitSpec, E: np.ndarray) -> tuple[np.ndarray, float, np.ndarray]:
    """:func:`survival_disturbance` and the horizontal force scale (N) the observer reads."""
    G, a = survival_disturbance(spec, E)
    return G, a, np.asarray(tune_norm(spec).w_scale_N, dtype=float)[0:2]


def survival_norms(
    spec: GaitSpec, A, B, E, C, D, Lambda_inv, gains: dict[str, np.ndarray]
) -> tuple[dict[str, float], PeriodicGain]:
    """The tune stage's certified periodic H2 norm (w -> survival output, whose force rows
    carry the MPC's forces plus v) of the normal MPC and of each gain as applied, and the
    least norm any correction K Lambda_inv reaches (:mod:`robustgait.analysis.periodic_gain`)."""
    G, a = survival_disturbance(spec, E)
    M = A.shape[0]
    Li = Lambda_inv[:M]
    out = {"normal": float(np.sqrt(periodic_h2(*shaped(A, G, C, a)).norm_sq))}
    for name, K in gains.items():
        F, Cz = A + law_term(B, K, Li), C + law_term(D, K, Li)
        out[name] = float(np.sqrt(periodic_h2(*shaped(F, G, Cz, a)).norm_sq))
    return out, periodic_h2_gain(A, B, G, C, D, Li, a)


def velocity_group(spec: GaitSpec, A, B, J, E, C, D, Lambda_inv) -> tuple[Group, PeriodicGain]:
    """``periodic_velocity``: the change of the MPC's tracked velocity of least periodic H2
    norm to the same survival output (:mod:`robustgait.analysis.velocity_channel`)."""
    G, a = survival_disturbance(spec, E)
    best = velocity_design(A, B, J, G, C, D, Lambda_inv, a)
    group = periodic_group(
        best,
        {"J": J},
        "the least periodic H2 norm (w -> survival output) of a change dv = K Lambda_inv_k dz "
        "of the horizontal velocity the MPC tracks over its horizon; J[k] = d u_k / d dv on "
        "the orbit; without the size limit",
    )
    group.units = {"K": "m/s per Floquet-coordinate unit", "J": "N per m/s"}
    return group, best


def periodic_group(best: PeriodicGain, data: dict[str, np.ndarray], meaning: str) -> Group:
    """A correction designed on the periodic loop: its K, ``data``, its certified survival
    norm, rho, the certificate and the search's iterations."""
    return Group(
        data={"K": best.K, **data},
        attrs={
            "survival_h2": float(np.sqrt(best.h2.norm_sq)),
            "rho": best.h2.rho,
            "certified": best.h2.certified,
            "iterations": best.iterations,
            "meaning": meaning,
        },
    )


def observer_group(spec: GaitSpec, A, B, E, ch: LawChannels) -> tuple[Group, ObserverDesign]:
    """``periodic_observer``: the certified survival norm of the normal MPC predicting with a
    disturbance observer's estimate, on the grid of filter gain and feedforward share
    (:mod:`robustgait.analysis.observer_channel`)."""
    G, a, scale = observer_disturbance(spec, E)
    od = observer_design(A, B, G, ch.C, ch.D, ch.J_w, ch.F_ff, scale, a)
    group = Group(
        data={"gains": od.gains, "feedforwards": od.feedforwards, "survival_h2": od.norms,
              "J_w": ch.J_w},
        attrs={
            "best_gain": od.gain,
            "best_feedforward": od.feedforward,
            "best_survival_h2": float(np.sqrt(od.h2.norm_sq)),
            "rho": od.h2.rho,
            "certified": od.h2.certified,
            "meaning": "the certified periodic H2 norm (w -> survival output) of the normal "
            "MPC whose prediction holds the observer's estimate w_hat (filter gain L = "
            "gains[i]) and whose first input also cancels the share c = feedforwards[j] of it; "
            "survival_h2[i, j], inf where not certified; J_w[k] = d u_k / d w_hat_xy",
        },
    )  # fmt: skip
    group.units = {"survival_h2": "1", "J_w": "N per N"}
    return group, od


def observer_bound_group(
    spec: GaitSpec, A, B, E, ch: LawChannels, Lambda_inv
) -> tuple[Group, PeriodicGain]:
    """``periodic_observer_bound``: the force term of least periodic H2 norm to the survival
    output on the loop with the observer at ``synth.observer_gain`` / ``observer_feedforward``
    (controller ``h2_observer``; :func:`~robustgait.analysis.observer_channel.
    observer_force_gain`). The observer's L and c are stored beside K: the law applies both."""
    G, a, scale = observer_disturbance(spec, E)
    L, c = spec.synth.observer_gain, spec.synth.observer_feedforward
    best = observer_force_gain(A, B, G, ch.C, ch.D, ch.J_w, ch.F_ff, Lambda_inv, L, c, scale, a)
    group = periodic_group(
        best,
        {"observer_gain": np.asarray(L), "observer_feedforward": np.asarray(c)},
        "the least periodic H2 norm (w -> survival output) of a force term v = K Lambda_inv_k "
        "dz added to the normal MPC predicting with a disturbance observer's estimate (filter "
        "gain observer_gain, feedforward share observer_feedforward); without the size limit",
    )
    group.units = {"K": "N per Floquet-coordinate unit", "observer_gain": "1",
                   "observer_feedforward": "1"}  # fmt: skip
    return group, best


def foothold_group(
    spec: GaitSpec, A, B, E, C, D, Lambda_inv, S
) -> tuple[Group, FootholdDesign, PeriodicH2]:
    """``periodic_foothold``: the force term and the touchdown offset of least periodic H2
    norm to the same survival output (:mod:`robustgait.analysis.foothold_channel`)."""
    G, a = survival_disturbance(spec, E)
    half = spec.gait.period_samples // 2
    sy = spec.synth
    fd = foothold_design(
        A, B, G, C, D, Lambda_inv, a, half, S,
        sy.foothold_coordinates, sy.foothold_budget_m or None,
    )  # fmt: skip
    F, Cz = applied_loop(A, B, C, D, Lambda_inv, fd, half, S)
    h2 = periodic_h2(*shaped(F, G, Cz, a))
    group = Group(
        data={"K": fd.K_v, "K_p": fd.K_p, "predictor": fd.predictor},
        attrs={
            "survival_h2": float(np.sqrt(h2.norm_sq)),
            "design_h2": float(np.sqrt(fd.gain.h2.norm_sq)),
            "rho": h2.rho,
            "certified": h2.certified,
            "iterations": fd.gain.iterations,
            "coordinates": sy.foothold_coordinates,
            "offset_budget_m": sy.foothold_budget_m,
            "meaning": "the least periodic H2 norm (w -> survival output, with the offset rows "
            "when offset_budget_m > 0) of a force term v = K Lambda_inv_k dz together with a "
            "touchdown offset dp on Raibert's footholds of the landing pair (front leg first), "
            "chosen one sample before touchdown: K_p Lambda_inv_k dz (coordinates floquet) or "
            "K_p zeta (invariant); predictor[j] maps the law's error at sample j to the offset "
            "the A1 adds at that re-plan; without the size limits",
        },
    )
    group.units = {"K": "N per Floquet-coordinate unit", "K_p": "m per coordinate unit",
                   "predictor": "m per unit of the law's error"}  # fmt: skip
    return group, fd, h2


def run(spec: GaitSpec, upstream: dict[str, Artifact], progress: Callable[[str], None]) -> Group:
    fl, lin = upstream["floquet"], upstream["linearize"]
    P = int(fl.attrs["period"])
    S = fl["S"]
    A_law, B_law, E_law, *_ = invariance.law_coordinates(
        S.shape[0] < S.shape[1], lin["A_cl"], lin["B"], lin["E"], lin["C"]
    )
    M = A_law.shape[0]
    A = np.stack([A_law[k % M] for k in range(P)])
    B = np.stack([B_law[k % M] for k in range(P)])
    A_bar, B_bar, E_bar, C_bar = fl["A_bar"], fl["B_bar"], fl["E_bar"], fl["C_bar"]
    Lambda_inv = fl["Lambda_inv"]
    vidx = fl["vertices"]
    ch = survival_law_output(spec, upstream["gait"], S)
    C_surv, D_surv, J_ref = ch.C, ch.D, ch.J_ref
    if spec.synth.output == "survival":
        C_bar = survival_bar(C_surv, fl["Lambda"])
    C_perf = performance_output(C_bar, fl["Lambda"], S, spec.synth.W_x)
    beta = float(spec.synth.sector_min)
    vertices = polytope_vertices(B_bar, E_bar, C_perf, vidx, beta)
    W_v = input_weight(spec.synth.W_v)
    w_scale = np.asarray(spec.synth.w_scale_N, dtype=float)
    root = Group()
    root.attrs = {
        "vertices": ",".join(str(int(k)) for k in vidx),
        "coordinates": str(fl.attrs.get("coordinates", "full")),
        "sector_min": beta,
    }
    progress(f"{' and '.join(NORMS)}: solving the LMIs over {len(vertices)} vertices, at once")
    first_res = _first_solves(spec, A_bar, vertices, W_v, w_scale, progress)
    for norm in NORMS:

        def certify_fn(res: SynthesisResult, norm=norm):
            return certify(
                norm,
                A_bar,
                vertices,
                B_bar,
                E_bar,
                C_perf,
                A,
                B,
                Lambda_inv,
                res.K,
                res.mu,
                W_v,
                w_scale,
            )

        res, cert, status = _solve_certified(
            norm, spec, A_bar, vertices, W_v, w_scale, certify_fn, progress, first_res[norm]
        )
        for msg in cert.warnings:
            progress(f"warning ({norm}): {msg}")
        g = Group()
        g.data = {
            "K": res.K,
            "S": S,
            "W_v": W_v,
            "W_x": np.asarray(spec.synth.W_x, dtype=float),
            "w_scale": w_scale,
            "vertex_norm_sq": cert.vertex_norm_sq,
            "stagewise_norm_sq": cert.stagewise_norm_sq,
            "closed_loop_multipliers": closed_loop_multipliers(A, B, res.K, Lambda_inv),
        }
        g.units = {"K": "N per Floquet-coordinate unit", "W_v": "m/N", "w_scale": "N"}
        g.attrs = {
            "mu": res.mu,
            "status": status,
            "solve_time_s": res.solve_time_s,
            "lmi_min_eig": res.lmi_min_eig,
            "K_norm": float(np.linalg.norm(res.K, 2)),
            "max_vertex_norm_sq": cert.max_vertex_norm_sq,
            "max_stagewise_norm_sq": float(np.max(cert.stagewise_norm_sq)),
            "stagewise_exceeds_mu": int(np.sum(cert.stagewise_norm_sq >= res.mu)),
            "periodic_spectral_radius": cert.periodic_spectral_radius,
            "periodic_spectral_radius_open": cert.periodic_spectral_radius_open,
            # what holds, each on its own: the bound mu at the vertices (Theorem 3), the bound
            # at every frozen k, and the stability of the periodic loop (rho < 1)
            "bound_holds_at_vertices": cert.holds,
            "bound_holds_every_k": cert.holds_every_k,
            "periodic_loop_stable": cert.stable,
            "sector_min": beta,
            "warnings": "; ".join(cert.warnings),
            "norm_definition": "||T||^2 from w_hat (w = diag(w_scale) w_hat) to "
            "z = [C_bar x_bar; W_x L Lambda x_bar (rows with W_x > 0); W_v v], Floquet "
            "coordinates of the law (x_bar = Lambda_inv S dz); vertices in the order of "
            "'vertices', then (sector_min < 1) the same with sector_min * B_bar",
        }
        progress(
            f"{norm}: mu {res.mu:.4g}, ||K|| {g.attrs['K_norm']:.3g}, max vertex "
            f"{cert.max_vertex_norm_sq:.4g}, rho {cert.periodic_spectral_radius:.4f} "
            f"(open {cert.periodic_spectral_radius_open:.4f}), {res.solve_time_s:.2f} s"
        )
        root.groups[norm] = g
    gains = {n: root.groups[n].data["K"] for n in NORMS}
    surv, best = survival_norms(spec, A_law, B_law, E_law, C_surv, D_surv, Lambda_inv, gains)
    for n in NORMS:
        root.groups[n].attrs["survival_h2"] = surv[n]
    root.attrs["survival_h2_normal"] = surv["normal"]
    root.groups["periodic_bound"] = periodic_group(
        best,
        {},
        "the least periodic H2 norm (w -> survival output, its force rows carrying the MPC's "
        "forces plus v) of any correction v = K Lambda_inv_k dz on this MPC, without the size "
        "limit; survival_h2 is that norm",
    )
    progress(
        "survival H2 (the tune norm) of the applied loop: "
        + ", ".join(f"{k} {v:.4f}" for k, v in surv.items() if k != "normal")
        + f" against normal {surv['normal']:.4f}; the best correction reaches "
        f"{np.sqrt(best.h2.norm_sq):.4f}"
    )
    root.groups["periodic_velocity"], vel = velocity_group(
        spec, A_law, B_law, J_ref, E_law, C_surv, D_surv, Lambda_inv
    )
    progress(
        f"as a change of the tracked velocity: {np.sqrt(vel.h2.norm_sq):.4f} "
        f"(rho {vel.h2.rho:.4f}, ||K_r|| {np.linalg.norm(vel.K, 2):.3g})"
    )
    if spec.synth.observer_grid:
        root.groups["periodic_observer"], od = observer_group(spec, A_law, B_law, E_law, ch)
        progress(
            "with a disturbance observer in the MPC's prediction: "
            + ", ".join(f"L {L:g} {n:.4f}" for L, n in zip(od.gains, od.norms[:, 0], strict=True))
            + f" (c 0); the grid's least {np.sqrt(od.h2.norm_sq):.4f} at L {od.gain:g}, "
            f"c {od.feedforward:g}"
        )
    root.groups["periodic_observer_bound"], ob = observer_bound_group(
        spec, A_law, B_law, E_law, ch, Lambda_inv
    )
    progress(
        f"a force term designed on that loop (L {spec.synth.observer_gain:g}, c "
        f"{spec.synth.observer_feedforward:g}): {np.sqrt(ob.h2.norm_sq):.4f} (rho "
        f"{ob.h2.rho:.4f}, ||K|| {np.linalg.norm(ob.K, 2):.3g}, {ob.iterations} iterations)"
    )
    root.groups["periodic_foothold"], fd, h2 = foothold_group(
        spec, A_law, B_law, E_law, C_surv, D_surv, Lambda_inv, S
    )
    progress(
        f"with the touchdown offset as a second input ({spec.synth.foothold_coordinates}): "
        f"{np.sqrt(h2.norm_sq):.4f} (rho {h2.rho:.4f}, ||K_p|| {np.linalg.norm(fd.K_p, 2):.3g})"
    )
    return root
