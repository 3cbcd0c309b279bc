"""Figures of the template validation: COM y/z with the push shaded (Fig. 4), f_z of the
front-right leg (Fig. 5), robustness margins, and trial success rates with intervals."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from robustgait.artifacts import Group
from robustgait.plots.figure import controller_color, plt, save


def _shade_push(ax, scenario: dict) -> None:
    if scenario["kind"] == "push":
        ax.axvspan(scenario["start_s"], scenario["end_s"], color="orange", alpha=0.15, label="push")


def com_plot(root: Group, path: Path) -> Path:
    sc = json.loads(root.attrs["scenario_json"])
    fig, ax = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    for name, g in root.groups.items():
        t, x = g.data["t"], g.data["x"]
        tag = "" if g.attrs["survived"] else f" (failed at {g.attrs['failure_time_s']:.2f} s)"
        ax[0].plot(t, x[:, 1], color=controller_color(name), label=f"{name}{tag}")
        ax[1].plot(t, x[:, 2], color=controller_color(name), label=name)
    for a in ax:
        _shade_push(a, sc)
        a.grid(alpha=0.3)
    ax[0].set_ylabel("COM y (m)")
    ax[1].set_ylabel("COM z (m)")
    ax[1].set_xlabel("time (s)")
    ax[0].legend(fontsize=8)
    ax[0].set_title(f"template, scenario '{root.attrs['scenario']}' (cf. Fig. 4)")
    return save(fig, path)


def fz_plot(root: Group, path: Path) -> Path:
    sc = json.loads(root.attrs["scenario_json"])
    fig, ax = plt.subplots(figsize=(9, 3.5))
    for name, g in root.groups.items():
        t = g.data["t"][: g.data["u"].shape[0]]
        ax.plot(t, g.data["u"][:, 2], color=controller_color(name), lw=0.8, label=name)
    _shade_push(ax, sc)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("f_z front right (N)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("front-right normal force (cf. Fig. 5)")
    return save(fig, path)


def margin_plot(root: Group, path: Path) -> Path:
    names = list(root.groups)
    fig, ax = plt.subplots(figsize=(6, 3.5))
    width = 0.35
    for j, axis in enumerate(("x", "y")):
        vals = [root.groups[n].attrs.get(f"margin_N_{axis}", np.nan) for n in names]
        ax.bar(np.arange(len(names)) + (j - 0.5) * width, vals, width, label=f"axis {axis}")
    ax.set_xticks(np.arange(len(names)), names)
    ax.set_ylabel("largest survivable peak (N)")
    ax.legend()
    ax.grid(alpha=0.3, axis="y")
    ax.set_title(f"push margins (+-{root.attrs.get('margin_tol_N', 2)} N)")
    return save(fig, path)


def success_plot(root: Group, path: Path) -> Path:
    names = list(root.groups)
    rate = np.array([root.groups[n].attrs.get("success_rate", np.nan) for n in names])
    lo = np.array([root.groups[n].attrs.get("ci_low", np.nan) for n in names])
    hi = np.array([root.groups[n].attrs.get("ci_high", np.nan) for n in names])
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.bar(names, rate, color=[controller_color(n) for n in names], alpha=0.7)
    # Wilson bounds can miss the rate by rounding at 0 % and 100 %: clip the error bars
    yerr = np.clip([rate - lo, hi - rate], 0.0, None)
    ax.errorbar(names, rate, yerr=yerr, fmt="none", ecolor="k", capsize=6)
    n_tr = root.groups[names[0]].attrs.get("trials", 0)
    # k/n over every bar, a bar of height 0 included (its interval's top says where)
    for x, name in enumerate(names):
        a = root.groups[name].attrs
        if "successes" in a and "trials" in a:
            top = hi[x] if np.isfinite(hi[x]) else rate[x]
            y = float(np.nan_to_num(top, nan=0.0)) + 0.02
            ax.text(x, y, f"{a['successes']}/{a['trials']}", ha="center", va="bottom", fontsize=8)
    ax.set_ylabel("success rate (Wilson 95 %)")
    ax.set_ylim(0, 1.12)
    ax.grid(alpha=0.3, axis="y")
    where = f"{root.attrs.get('plant', 'srb')}, '{root.attrs['scenario']}'"
    if "magnitude" in root.attrs:
        where += f" at {root.attrs['magnitude_field']} = {root.attrs['magnitude']:g}"
    ax.set_title(f"{where}: {n_tr} paired trials per controller")
    return save(fig, path)


def template_plots(path: Path, root: Group) -> list[Path]:
    stem = path.with_suffix("")
    mode = root.attrs["mode"]
    if mode == "sweep":
        return [margin_plot(root, Path(f"{stem}-margins.png"))]
    if mode == "trials":
        return [success_plot(root, Path(f"{stem}-success.png"))]
    return [com_plot(root, Path(f"{stem}-com.png")), fz_plot(root, Path(f"{stem}-fz.png"))]
