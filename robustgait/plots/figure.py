"""Matplotlib on the Agg backend, and an atomic PNG save."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from robustgait.files import write_atomic  # noqa: E402

__all__ = ["COLORS", "controller_color", "plt", "save"]

#: One color per controller in every figure.
COLORS = {
    "normal": "k", "h2": "tab:blue", "hinf": "tab:red", "damper": "tab:green",
    "h2_periodic": "tab:cyan", "h2_foothold": "tab:olive", "h2_velocity": "tab:brown",
    "observer": "tab:purple", "h2_observer": "tab:pink", "lean": "tab:gray",
    "rmpc2": "tab:orange", "rmpc3": "gold",
}  # fmt: skip


def controller_color(name: str) -> str:
    """The controller's color (a fixed fallback for any other name)."""
    return COLORS.get(name, "tab:purple")


def save(fig, path: Path, metadata: dict[str, str] | None = None) -> Path:
    """Write the figure as PNG atomically (:func:`robustgait.files.write_atomic`), with
    ``metadata`` in its text chunks."""
    try:
        return write_atomic(Path(path), lambda tmp: fig.savefig(
            tmp, format="png", dpi=110, bbox_inches="tight", metadata=metadata))  # fmt: skip
    finally:
        plt.close(fig)
