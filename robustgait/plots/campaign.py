"""Figures of a trial campaign (either plant), beside its artifact ``<stem>.h5``:

* ``<stem>-success.png``: success rate per controller, bars with Wilson 95 % intervals
  (Fig. 6);
* ``<stem>-survival.png``: fraction of trials still going against distance travelled (terrain,
  Fig. 10) or against time (forces), as the artifact stores it (``survival_grid``,
  ``survival_fraction``);
* ``<stem>-failure-times.png``: histogram of the failure times per controller;
* ``<stem>-com.png`` (push scenarios, e.g. ``payload_push``): COM y and z of every trial,
  one colour per controller (Fig. 11).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
from matplotlib.ticker import MaxNLocator

from robustgait.artifacts import Group
from robustgait.plots.figure import controller_color, plt, save
from robustgait.plots.template import success_plot

__all__ = ["campaign_plots"]


def _controllers(root: Group) -> list[str]:
    return [c for c in json.loads(root.attrs["controllers_json"]) if root.groups[c].attrs["trials"]]


def survival_plot(root: Group, path: Path) -> Path:
    sc = json.loads(root.attrs["scenario_json"])
    terrain = bool(sc.get("terrain"))
    fig, ax = plt.subplots(figsize=(6.5, 3.8))
    for c in _controllers(root):
        g = root.groups[c]
        ax.step(
            g.data["survival_grid"],
            g.data["survival_fraction"],
            where="post",
            color=controller_color(c),
            label=f"{c} ({g.attrs['successes']}/{g.attrs['trials']})",
        )
    ax.set_xlabel("distance travelled (m)" if terrain else "time (s)")
    ax.set_ylabel("fraction of trials still going")
    ax.set_ylim(0, 1.02)
    ax.grid(alpha=0.3)
    ax.legend()
    ax.set_title(
        f"'{root.attrs['scenario']}' at {root.attrs['magnitude_field']} = "
        f"{root.attrs['magnitude']:g}"
    )
    return save(fig, path)


def failure_time_plot(root: Group, path: Path) -> Path:
    """Failed trials per failure-time bin, the controllers' bars side by side in each bin
    (drawn over each other, step outlines of equal counts hide one another)."""
    fig, ax = plt.subplots(figsize=(6.5, 3.5))
    names = _controllers(root)
    times = [root.groups[c].data["failure_time_s"] for c in names]
    times = [t[np.isfinite(t)] for t in times]
    top = max((float(t.max()) for t in times if t.size), default=1.0)
    bins = np.linspace(0.0, max(top, 1e-3), 21)
    width = np.diff(bins)[0] / max(len(names), 1)
    for i, (c, t) in enumerate(zip(names, times, strict=True)):
        counts, _ = np.histogram(t, bins=bins)
        ax.bar(bins[:-1] + (i + 0.5) * width, counts, width=width, color=controller_color(c),
               alpha=0.8, label=f"{c} ({t.size} failed)")  # fmt: skip
    ax.yaxis.set_major_locator(MaxNLocator(integer=True))  # counts of trials: whole numbers
    ax.set_xlabel("failure time (s)")
    ax.set_ylabel("failed trials per bin")
    ax.grid(alpha=0.3)
    ax.legend()
    ax.set_title(f"'{root.attrs['scenario']}': when trials fail")
    return save(fig, path)


def com_traces_plot(root: Group, path: Path) -> Path:
    sc = json.loads(root.attrs["scenario_json"])
    fig, ax = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True)
    for c in _controllers(root):
        g = root.groups[c]
        t, y, z = (g.data[k] for k in ("trace_t_s", "trace_com_y_m", "trace_com_z_m"))
        for j in range(t.shape[0]):
            lab = c if j == 0 else None
            ax[0].plot(t[j], y[j], color=controller_color(c), lw=0.8, alpha=0.6, label=lab)
            ax[1].plot(t[j], z[j], color=controller_color(c), lw=0.8, alpha=0.6)
    ax[0].set_ylabel("COM y (m)")
    ax[1].set_ylabel("COM z (m)")
    ax[1].set_xlabel("time (s)")
    for a in ax:
        a.grid(alpha=0.3)
    ax[0].legend()
    payload = sc.get("payload_kg", 0.0)
    ax[0].set_title(
        f"'{root.attrs['scenario']}': peak {root.attrs['magnitude']:g} N"
        + (f", payload {payload:g} kg" if payload and math.isfinite(payload) else "")
        + " (push start shifted per seed)"
    )
    return save(fig, path)


def campaign_plots(path: Path, root: Group) -> list[Path]:
    stem = Path(path).with_suffix("")
    if not _controllers(root):
        return []
    out = [
        success_plot(_success_root(root), Path(f"{stem}-success.png")),
        survival_plot(root, Path(f"{stem}-survival.png")),
        failure_time_plot(root, Path(f"{stem}-failure-times.png")),
    ]
    if "trace_t_s" in root.groups[_controllers(root)[0]].data:
        out.append(com_traces_plot(root, Path(f"{stem}-com.png")))
    return out


def _success_root(root: Group) -> Group:
    """The controllers with trials, as the bar chart of the template module expects them."""
    return Group(attrs=dict(root.attrs), groups={c: root.groups[c] for c in _controllers(root)})
