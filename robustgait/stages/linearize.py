"""Stage ``linearize``: closed-loop Jacobians along the orbit (eq. 9, 28-30).

Reads ``gait.h5``; writes ``linearize.h5`` with the chosen method's A_cl, B, E, C and the
paper's eq. (30) Jacobians always, plus the period-map finite-difference check (trap 1).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from robustgait.analysis.certify import periodic_product, spectral_radius
from robustgait.analysis.jacobians import exact_linearization, foothold_lift, paper_linearization
from robustgait.analysis.orbit import period_map
from robustgait.artifacts import Artifact, Group
from robustgait.assemble import template_loop
from robustgait.errors import UserError
from robustgait.model.srb import NX
from robustgait.sim.template import TemplateLoop
from robustgait.spec import GaitSpec

NAME = "linearize"
UPSTREAM: tuple[str, ...] = ("gait",)

RTOL_PERIOD_MAP = 1e-5  # product of step Jacobians vs central FD of the period map
ORBIT_DRIFT_TOL = 1e-8  # re-simulated orbit must reproduce gait.h5 to this (m, m/s, rad)


class LinearizeError(UserError, RuntimeError):
    """The Jacobians do not describe the closed loop; the message names the fix."""


def period_map_fd(loop: TemplateLoop, x0: np.ndarray, h: float) -> np.ndarray:
    """Central finite differences of the period map x~_0 -> z_M (16 x 12)."""
    cols = []
    for j in range(NX):
        e = np.zeros(NX)
        e[j] = h
        zp = period_map(loop, x0 + e)[0][-1]
        zm = period_map(loop, x0 - e)[0][-1]
        cols.append((zp - zm) / (2 * h))
    return np.stack(cols, axis=1)


def run(spec: GaitSpec, upstream: dict[str, Artifact], progress: Callable[[str], None]) -> Group:
    gait = upstream["gait"]
    loop = template_loop(spec)
    Z, _U, sols = period_map(loop, gait["z_aug"][0, :NX])
    drift = float(np.abs(Z - gait["z_aug"]).max())
    if drift > ORBIT_DRIFT_TOL:
        raise LinearizeError(
            f"the orbit in gait.h5 does not reproduce (drift {drift:.1e}); re-run "
            "`robustgait gait SPEC`"
        )
    progress("exact Jacobians (complex step through the KKT system)")
    exact = exact_linearization(loop, Z, [s.qp for s in sols])
    progress("paper Jacobians (eq. 29-30)")
    paper = paper_linearization(loop, Z)
    progress("central differences of the period map")
    fd = period_map_fd(loop, Z[0, :NX], spec.linearize.fd_step)
    lift = foothold_lift(loop, Z[0, :NX])
    err_exact = float(np.linalg.norm(periodic_product(exact.A_cl) @ lift - fd) / np.linalg.norm(fd))
    fd_x = fd[:NX]
    err_paper = float(np.linalg.norm(periodic_product(paper.A_cl) - fd_x) / np.linalg.norm(fd_x))
    chosen = exact if spec.linearize.method == "exact" else paper
    err_chosen = err_exact if chosen is exact else err_paper
    if chosen is exact and err_exact > RTOL_PERIOD_MAP:
        raise LinearizeError(
            f"exact Jacobians disagree with the period map (rel. error {err_exact:.1e} > "
            f"{RTOL_PERIOD_MAP:.0e}): the orbit is not smooth (active constraints?); check "
            "constraint_margin in gait.h5"
        )
    g = Group()
    g.data = {
        "A_cl": chosen.A_cl,
        "B": chosen.B,
        "E": chosen.E,
        "C": chosen.C,
        "A_cl_paper": paper.A_cl,
        "B_paper": paper.B,
        "E_paper": paper.E,
        "period_map_fd": fd,
        "foothold_lift": lift,
    }
    g.units = {"B": "state units per N", "E": "state units per N", "B_paper": "per N"}
    g.attrs = {
        "method": chosen.method,
        "n": chosen.n,
        "period_map_fd_rel_err": err_chosen,
        "period_map_fd_rel_err_exact": err_exact,
        "period_map_fd_rel_err_paper": err_paper,
        "rho_exact": spectral_radius(periodic_product(exact.A_cl)),
        "rho_paper": spectral_radius(periodic_product(paper.A_cl)),
        "rho_fd_period_map": spectral_radius(fd_x),
        "observed_contraction": gait.attrs["observed_contraction"],
        "state_layout": "x~ (12) then p_front (2), p_rear (2) for exact; x~ (12) for paper",
    }
    progress(
        f"rho(Phi): exact {g.attrs['rho_exact']:.4f}, paper {g.attrs['rho_paper']:.4f}, "
        f"observed {g.attrs['observed_contraction']:.4f}; FD rel. error exact {err_exact:.1e}"
    )
    return g
