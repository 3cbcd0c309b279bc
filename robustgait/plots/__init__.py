"""PNG figures beside the artifacts (matplotlib, Agg backend), written atomically."""

from __future__ import annotations

from pathlib import Path

from robustgait.plots.synthesis import gait_plot, h_norm_plot, multipliers_plot, stagewise_plot
from robustgait.plots.tune import tune_plot


def for_stage(stage: str, folder: Path) -> list[Path]:
    """The figures a synthesis stage's artifact supports."""
    makers = {
        "tune": [tune_plot],
        "gait": [gait_plot],
        "floquet": [h_norm_plot, multipliers_plot],
        "synth": [multipliers_plot, stagewise_plot],
    }.get(stage, [])
    return [m(folder) for m in makers]
