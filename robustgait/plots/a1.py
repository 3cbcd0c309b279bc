"""Figures of a full-order A1 validation (paper Fig. 7-8 and the push study of §VI-B).

* ``a1-<scenario>-states.png``: COM height, lateral position and forward speed against time,
  one line per controller, the push shaded, failures marked.
* ``a1-<scenario>-forces.png``: the front-right leg's desired (MPC, f_des) against realized
  (MuJoCo contact) vertical force over a 2 s window, one row per controller (cf. Fig. 7-8),
  and realized against desired stance forces of all legs with the run's slopes (trap 20).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from robustgait.plots.figure import controller_color, plt, save

__all__ = ["a1_plots"]

FORCE_WINDOW_S = 2.0  # length of the force time series shown
LEG_FR = 0
AXIS_COLORS = ("tab:blue", "tab:orange", "tab:green")
DESIRED_COLOR = "0.55"  # grey: distinct from every controller colour, black included


class GroupLike(Protocol):
    data: Mapping[str, np.ndarray]
    attrs: Mapping[str, Any]


def _shade_push(ax, attrs: Mapping[str, Any]) -> None:
    t0, t1 = attrs.get("push_start_s", math.nan), attrs.get("push_end_s", math.nan)
    if math.isfinite(float(t0)) and math.isfinite(float(t1)):
        ax.axvspan(float(t0), float(t1), color="0.85", zorder=0, lw=0)


def _mark_failure(ax, attrs: Mapping[str, Any], color: str) -> None:
    tf = float(attrs.get("failure_time_s", math.nan))
    if not bool(attrs.get("survived", True)) and math.isfinite(tf):
        ax.axvline(tf, color=color, ls=":", lw=1.0)


def _states_figure(
    groups: Mapping[str, GroupLike], path: Path, scenario: str, robot: str = "A1"
) -> Path:
    fig, axes = plt.subplots(3, 1, figsize=(7.5, 6.5), sharex=True, layout="constrained")
    first = next(iter(groups.values()))
    for ax in axes:
        _shade_push(ax, first.attrs)
    for name, g in groups.items():
        d, a, c = g.data, g.attrs, controller_color(name)
        t = np.asarray(d["t"])
        if t.size == 0:
            continue
        com = np.asarray(d["com"])
        speed = np.asarray(d["x_srb"])[:, 3]
        status = "survived" if a.get("survived", True) else f"failed at {a['failure_time_s']:.2f} s"
        label = f"{name} ({status})"
        axes[0].plot(t, com[:, 2], color=c, lw=1.0, label=label)
        axes[1].plot(t, com[:, 1], color=c, lw=1.0)
        axes[2].plot(t, speed, color=c, lw=0.8)
        for ax in axes:
            _mark_failure(ax, a, c)
    axes[0].set_ylabel("COM height (m)")
    axes[1].set_ylabel("COM y (m)")
    axes[2].set_ylabel("forward speed (m/s)")
    axes[2].set_xlabel("t (s)")
    axes[0].legend(fontsize=8, loc="best")
    axes[0].set_title(f"{robot} (MuJoCo), scenario '{scenario}'", fontsize=10)
    for ax in axes:
        ax.grid(alpha=0.3)
    return save(fig, path)


def _window(attrs: Mapping[str, Any], t: np.ndarray) -> tuple[float, float]:
    t0 = float(attrs.get("push_start_s", math.nan))
    if not math.isfinite(t0):
        t0 = max(float(t[0]), float(t[-1]) - FORCE_WINDOW_S)
    return t0, t0 + FORCE_WINDOW_S


def _forces_figure(
    groups: Mapping[str, GroupLike], path: Path, scenario: str, robot: str = "A1"
) -> Path:
    n = len(groups)
    fig, axes = plt.subplots(n, 2, figsize=(10, 2.4 * n + 0.6), squeeze=False, layout="constrained")
    for i, (name, g) in enumerate(groups.items()):
        d, a = g.data, g.attrs
        ax_t, ax_s = axes[i]
        t = np.asarray(d["t"])
        if t.size == 0:
            ax_t.set_title(f"{name}: no samples")
            continue
        f_des, f_real = np.asarray(d["f_des"]), np.asarray(d["f_real"])
        lo, hi = _window(a, t)
        sel = (t >= lo) & (t <= hi)
        # desired dashed grey, realized in the controller's colour (black for the normal MPC)
        ax_t.plot(t[sel], f_des[sel, LEG_FR, 2], color=DESIRED_COLOR, ls="--", lw=1.0,
                  label="f_des (MPC)")  # fmt: skip
        ax_t.plot(
            t[sel], f_real[sel, LEG_FR, 2], color=controller_color(name), lw=1.0, label="realized"
        )
        ax_t.set_ylabel(f"{name}: FR f_z (N)")
        ax_t.grid(alpha=0.3)
        ax_t.legend(fontsize=7, loc="upper right")
        stance = np.asarray(d["contact"]).astype(bool)
        slopes = np.asarray(a.get("force_transmission", [math.nan] * 3), dtype=float)
        for axis, col in enumerate(AXIS_COLORS):
            lab = "xyz"[axis]
            ax_s.plot(
                f_des[stance][:, axis],
                f_real[stance][:, axis],
                ".",
                ms=1.5,
                color=col,
                alpha=0.4,
                label=f"{lab}: slope {slopes[axis]:.2f}",
            )
        lim = float(np.nanmax(np.abs(f_des[stance]))) if stance.any() else 1.0
        ax_s.plot([-lim, lim], [-lim, lim], color="k", lw=0.6)
        ax_s.set_xlabel("desired (N)")
        ax_s.set_ylabel("realized (N)")
        ax_s.legend(fontsize=7, loc="upper left", markerscale=6)
        ax_s.grid(alpha=0.3)
    axes[-1][0].set_xlabel("t (s)")
    fig.suptitle(f"{robot} ground-reaction forces, scenario '{scenario}'", fontsize=10)
    return save(fig, path)


def a1_plots(
    groups: Mapping[str, GroupLike], folder: Path, scenario_name: str, robot: str = "A1"
) -> list[Path]:
    """Write the full-order validation figures for ``groups`` (controller name -> trial group)
    of the robot named ``robot``.

    Parameters
    ----------
    groups : mapping
        One entry per controller, each with ``.data`` (the series of
        :func:`robustgait.validation.a1.run_a1_trial`) and ``.attrs``.
    folder : Path
        Where the PNGs go (created if missing).
    scenario_name : str
        Used in the file names and titles.

    Returns
    -------
    list of Path
        The written figures.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    if not groups:
        return []
    return [
        _states_figure(groups, folder / f"a1-{scenario_name}-states.png", scenario_name, robot),
        _forces_figure(groups, folder / f"a1-{scenario_name}-forces.png", scenario_name, robot),
    ]
