"""The tune stage's figure: the search, and the trade-off between the output's channels."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from robustgait.artifacts import load
from robustgait.plots.figure import plt
from robustgait.plots.figure import save as _save

REFERENCE_COLORS = {False: "tab:blue", True: "tab:orange"}  # absolute, re-anchored


def tune_plot(folder: Path) -> Path:
    """Left: the norm of every evaluation in search order (filled: feasible), the start and
    the chosen design marked. Right: rms velocity against rms reach (each in its budget), the
    colour the rms attitude: what the norm trades."""
    art = load(folder / "tune.h5")
    ev = art.group("evaluations").data
    h2, feas, rean = ev["h2"], ev["feasible"].astype(bool), ev["reanchored"].astype(bool)
    chosen = int(art.attrs["chosen_index"])
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.2))
    idx = np.arange(h2.size)
    finite = np.isfinite(h2)
    for r in (False, True):
        m = rean == r
        if not m.any():
            continue
        lab = "re-anchored" if r else "absolute"
        c = REFERENCE_COLORS[r]
        ax[0].plot(idx[m & feas], h2[m & feas], "o", color=c, ms=4, label=f"{lab}, feasible")
        bad = m & ~feas & finite
        ax[0].plot(idx[bad], h2[bad], "o", mfc="none", color=c, ms=4, label=f"{lab}, infeasible")
    ax[0].plot(chosen, h2[chosen], "k*", ms=14, label="chosen")
    starts = json.loads(art.attrs["start_h2_json"])
    for ref, val in starts.items():
        ax[0].axhline(val, ls=":", color=REFERENCE_COLORS[ref == "reanchored"], lw=1)
    ax[0].set_xlabel("evaluation (search order; dotted: each reference's start)")
    ax[0].set_ylabel("H2 norm, w -> survival output (budget units)")
    ax[0].set_yscale("log")
    ax[0].legend(fontsize=7)
    ax[0].grid(alpha=0.3)
    v, force, reach = (np.sqrt(ev[f"{c}_sq"]) for c in ("velocity", "force", "reach"))
    ok = finite & np.isfinite(v)
    sc = ax[1].scatter(v[ok & feas], force[ok & feas], c=reach[ok & feas], cmap="viridis", s=18)
    ax[1].scatter(v[ok & ~feas], force[ok & ~feas], facecolors="none", edgecolors="grey", s=18,
                  label="infeasible")  # fmt: skip
    ax[1].plot(v[chosen], force[chosen], "k*", ms=14, label="chosen")
    if sc.get_array() is not None and sc.get_array().size:
        fig.colorbar(sc, ax=ax[1], label="rms foothold-to-hip reach (budget units)")
    ax[1].set_xlabel("rms horizontal velocity error (budget units)")
    ax[1].set_ylabel("rms stance-force deviation of the MPC (budget units)")
    ax[1].legend(fontsize=7)
    ax[1].grid(alpha=0.3)
    d = json.loads(art.attrs["chosen_json"])
    fig.suptitle(
        f"tune: chosen {d['position_reference']}, Q r {d['q_r']:.2g}, v {d['q_v']:.2g}, att "
        f"{d['q_att']:.2g}, omega {d['q_w']:.2g}, k_v {d['raibert_gain_s']:.3g} s, mu "
        f"{d['friction_mu']:.2g}: H2 {h2[chosen]:.3f}",
        fontsize=9,
    )
    return _save(fig, folder / "tune.png")
