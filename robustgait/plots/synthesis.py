"""Figures of the synthesis stages: orbit, ||H_k|| (Fig. 3), multipliers, stagewise norms."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from robustgait.artifacts import Artifact, ArtifactError, load, stale_inputs
from robustgait.plots.figure import plt
from robustgait.plots.figure import save as _save


def gait_plot(folder: Path) -> Path:
    art = load(folder / "gait.h5")
    x, xd, u = art["x"], art["x_des"], art["u"]
    k = np.arange(x.shape[0])
    fig, ax = plt.subplots(2, 2, figsize=(10, 6), sharex=True)
    for i, lab in enumerate("xyz"):
        ax[0, 0].plot(k, x[:, i] - xd[:, i], label=f"{lab} - {lab}_des")
    ax[0, 0].set_ylabel("COM position error (m)")
    for i, lab in enumerate(("roll", "pitch", "yaw")):
        ax[0, 1].plot(k, np.degrees(x[:, 6 + i]), label=lab)
    ax[0, 1].set_ylabel("angle (deg)")
    for i, lab in enumerate(("vx", "vy", "vz")):
        ax[1, 0].plot(k, x[:, 3 + i], label=lab)
    ax[1, 0].set_ylabel("COM velocity (m/s)")
    for leg, name in enumerate(("FR", "FL", "RR", "RL")):
        ax[1, 1].plot(k, u[:, 3 * leg + 2], label=f"f_z {name}")
    ax[1, 1].set_ylabel("normal force (N)")
    for a in ax.flat:
        a.legend(fontsize=7)
        a.grid(alpha=0.3)
    for a in ax[1]:
        a.set_xlabel("sample k")
    fig.suptitle(f"periodic orbit (residual {art.attrs['period_residual']:.1e})")
    return _save(fig, folder / "gait_orbit.png")


def h_norm_plot(folder: Path) -> Path:
    """||H_k|| over k, the paper's Fig. 3, with the vertices marked."""
    art = load(folder / "floquet.h5")
    H = art["H_norm"]
    v = art["vertices"]
    fig, ax = plt.subplots(figsize=(7, 3.5))
    ax.plot(np.arange(H.size), H, "o-", ms=3, label="||H_k||_2")
    ax.plot(v, H[v], "rs", ms=7, mfc="none", label="vertices")
    ax.set_xlabel("sample k")
    ax.set_ylabel("||H_k||_2")
    ax.set_yscale("log")
    ax.grid(alpha=0.3)
    ax.legend()
    ax.set_title("Floquet-coordinate input/output matrices over a period (cf. Fig. 3)")
    return _save(fig, folder / "H_norm.png")


def multipliers_plot(folder: Path) -> Path:
    """Floquet multipliers with the unit circle: normal MPC and with each gain."""
    fl = load(folder / "floquet.h5")
    fig, ax = plt.subplots(figsize=(5.5, 5.5))
    t = np.linspace(0, 2 * np.pi, 400)
    ax.plot(np.cos(t), np.sin(t), "k-", lw=0.8)
    lam = fl["multipliers"]
    ax.plot(lam.real, lam.imag, "ko", mfc="none", label="normal MPC")
    s = _current_synth(folder / "synth.h5")
    if s is not None:
        for name, marker in (("h2", "b^"), ("hinf", "rs")):
            if name in s.root.groups:
                cl = s.group(name).data["closed_loop_multipliers"]
                rho = s.group(name).attrs["periodic_spectral_radius"]
                ax.plot(cl.real, cl.imag, marker, mfc="none", label=f"{name} (rho {rho:.3f})")
    ax.set_aspect("equal")
    ax.set_xlabel("Re")
    ax.set_ylabel("Im")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("Floquet multipliers per period")
    return _save(fig, folder / "multipliers.png")


def _current_synth(path: Path) -> Artifact | None:
    """``synth.h5`` if it reads and was made from the floquet.h5 beside it; None otherwise (a
    damaged or stale synth artifact is the synth stage's to rebuild, not a reason to stop the
    floquet stage, and its multipliers belong to another transform)."""
    if not path.is_file():
        return None
    try:
        art = load(path)
    except ArtifactError:
        return None
    return None if stale_inputs(art) else art


def stagewise_plot(folder: Path) -> Path:
    """Norm squared of the frozen closed loop at every k against mu, per gain."""
    s = load(folder / "synth.h5")
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.5))
    for ax, name in zip(axes, ("h2", "hinf"), strict=True):
        g = s.group(name)
        st = g.data["stagewise_norm_sq"]
        k = np.arange(st.size)
        finite = np.isfinite(st)
        ax.semilogy(k[finite], st[finite], "o-", ms=3, label="||T_k||^2 (frozen k)")
        if (~finite).any():
            ax.plot(
                k[~finite],
                np.full((~finite).sum(), np.nanmax(st[finite]) * 2),
                "rx",
                label="unstable frozen k",
            )
        ax.axhline(g.attrs["mu"], color="k", ls="--", label=f"mu = {g.attrs['mu']:.3g}")
        ax.set_title(name)
        ax.set_xlabel("sample k")
        ax.set_ylabel("||T_k||^2 of the frozen loop (log)" if ax is axes[0] else "")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    return _save(fig, folder / "stagewise_norms.png")
