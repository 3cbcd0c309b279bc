"""The figure of result records: each (record, controller)'s success rate with its Wilson 95 %
interval, one bar per row of the records' table (``<!-- figure: ... -> PNG -->`` in a page)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from robustgait.plots.figure import controller_color, plt, save

__all__ = ["records_figure"]


def records_figure(bars: list[tuple[str, str, dict[str, Any]]], path: Path, digest: str) -> Path:
    """Bars of success with Wilson 95 % intervals, top to bottom in the order given: each a
    (label, controller, summary with k, n, rate, ci_low, ci_high). ``digest`` (of the records'
    summaries) goes into the PNG's text, so a stale figure is found without drawing it again."""
    fig, ax = plt.subplots(figsize=(7.5, 0.9 + 0.32 * len(bars)))
    for i, (_, c, s) in enumerate(bars):
        y = len(bars) - 1 - i
        ax.barh(y, s["rate"], color=controller_color(c), alpha=0.75)
        err = [[max(s["rate"] - s["ci_low"], 0.0)], [max(s["ci_high"] - s["rate"], 0.0)]]
        ax.errorbar(s["rate"], y, xerr=err, color="0.2", capsize=3, lw=1)  # rounding at 0 or 1
        ax.text(s["ci_high"] + 0.015, y, f"{s['k']}/{s['n']}", va="center", fontsize=8)
    ax.set_yticks(range(len(bars)), [label for label, _, _ in reversed(bars)], fontsize=8)
    ax.set_xlim(0, 1.16)
    ax.set_xticks([0, 0.2, 0.4, 0.6, 0.8, 1.0])
    ax.set_xlabel("success (Wilson 95 % interval)")
    ax.grid(axis="x", alpha=0.3)
    return save(fig, path, metadata={"Description": f"robustgait records {digest}"})
