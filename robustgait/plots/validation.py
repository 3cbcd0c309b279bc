"""Figures of a validation artifact, by plant."""

from __future__ import annotations

from pathlib import Path

from robustgait.artifacts import Group


def validation_plots(path: Path, root: Group) -> list[Path]:
    if root.attrs["mode"] == "trials":
        from robustgait.plots.campaign import campaign_plots

        return campaign_plots(path, root)
    if root.attrs["plant"] == "srb":
        from robustgait.plots.template import template_plots

        return template_plots(path, root)
    from robustgait.plots.a1 import a1_plots

    return a1_plots(root.groups, path.parent, root.attrs["scenario"])
