"""Matplotlib on the Agg backend, and an atomic PNG save."""

from __future__ import annotations

import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

__all__ = ["COLORS", "controller_color", "plt", "save"]

#: One color per controller in every figure.
COLORS = {"normal": "k", "h2": "tab:blue", "hinf": "tab:red", "damper": "tab:green"}


def controller_color(name: str) -> str:
    """The controller's color (a fixed fallback for any other name)."""
    return COLORS.get(name, "tab:purple")


def save(fig, path: Path) -> Path:
    """Write the figure to a temporary file beside ``path``, then rename it."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp.png")
    fig.savefig(tmp, dpi=110, bbox_inches="tight")
    plt.close(fig)
    os.replace(tmp, path)
    return path
