"""The figures as a reader of the paper sees them, and the plots' reads of other artifacts."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from robustgait.artifacts import Group, write_artifact


@pytest.fixture
def floquet_folder(tmp_path, spec) -> Path:
    """A hand-made floquet.h5 (multipliers only) and a synth.h5 made from it."""
    lam = np.exp(1j * np.linspace(0, 3, 12)) * 0.5
    write_artifact(tmp_path / "floquet.h5", "floquet", spec, Group(data={"multipliers": lam}))
    syn = Group(
        groups={
            name: Group(data={"closed_loop_multipliers": 0.5 * lam},
                        attrs={"periodic_spectral_radius": 0.25})  # fmt: skip
            for name in ("h2", "hinf")
        }
    )
    write_artifact(tmp_path / "synth.h5", "synth", spec, syn, [tmp_path / "floquet.h5"])
    return tmp_path


def test_the_multipliers_plot_reads_a_current_synth(floquet_folder) -> None:
    from robustgait.plots.synthesis import _current_synth, multipliers_plot

    assert _current_synth(floquet_folder / "synth.h5") is not None
    assert multipliers_plot(floquet_folder).stat().st_size > 5_000


@pytest.mark.parametrize("damage", ["truncate", "stale"])
def test_a_damaged_or_stale_synth_does_not_stop_the_floquet_plots(floquet_folder, spec, damage):
    """``run`` with floquet.h5 and synth.h5 both damaged rebuilds floquet, whose multipliers
    plot must then not read the damaged (or the old) synth.h5."""
    from robustgait.plots.synthesis import _current_synth, multipliers_plot

    syn = floquet_folder / "synth.h5"
    if damage == "truncate":
        syn.write_bytes(syn.read_bytes()[:1000])
    else:  # a new floquet.h5: synth.h5 was made from the old one
        lam = np.exp(1j * np.linspace(0, 2, 12))
        write_artifact(floquet_folder / "floquet.h5", "floquet", spec,
                       Group(data={"multipliers": lam}))  # fmt: skip
    assert _current_synth(syn) is None
    assert multipliers_plot(floquet_folder).is_file()


# ----------------------------------------------------------------------------- what a reader sees
@pytest.fixture
def figures(monkeypatch):
    """The figures the plot functions would save, kept open for inspection."""
    import robustgait.plots.a1 as a1
    import robustgait.plots.campaign as campaign
    import robustgait.plots.synthesis as synthesis
    import robustgait.plots.template as template

    kept: dict[str, object] = {}

    def keep(fig, path):
        kept[Path(path).name] = fig
        return Path(path)

    for mod in (a1, campaign, template):
        monkeypatch.setattr(mod, "save", keep)
    monkeypatch.setattr(synthesis, "_save", keep)
    return kept


def _campaign_root(failures: dict[str, list[float]], n: int) -> Group:
    import json

    groups = {}
    for c, times in failures.items():
        t = np.full(n, np.nan)
        t[: len(times)] = times
        k = n - len(times)
        groups[c] = Group(
            data={"failure_time_s": t},
            attrs={"trials": n, "successes": k, "success_rate": k / n,
                   "ci_low": max(k / n - 0.2, 0.0), "ci_high": min(k / n + 0.2, 1.0)},
        )  # fmt: skip
    attrs = {"controllers_json": json.dumps(list(failures)), "scenario": "push",
             "magnitude_field": "peak_N", "magnitude": 70.0, "plant": "a1"}  # fmt: skip
    return Group(attrs=attrs, groups=groups)


def test_failure_time_bars_sit_side_by_side_with_whole_counts(figures, tmp_path) -> None:
    from robustgait.plots.campaign import failure_time_plot

    root = _campaign_root({"normal": [1.0, 1.1, 3.0], "h2": [1.05, 3.02], "hinf": []}, 5)
    failure_time_plot(root, tmp_path / "f.png")
    ax = figures["f.png"].axes[0]
    bars = [(p.get_x(), p.get_x() + p.get_width()) for p in ax.patches if p.get_height() > 0]
    bars.sort()
    assert all(a1 <= b0 + 1e-12 for (_, a1), (b0, _) in zip(bars, bars[1:], strict=False))
    assert sum(p.get_height() for p in ax.patches) == 5
    ticks = [t for t in ax.get_yticks() if 0 <= t <= ax.get_ylim()[1]]
    assert ticks and all(float(t).is_integer() for t in ticks), ticks


def test_every_success_bar_has_its_k_of_n_label(figures, tmp_path) -> None:
    from robustgait.plots.template import success_plot

    root = _campaign_root({"normal": [1.0] * 5, "h2": [2.0], "hinf": []}, 5)
    success_plot(root, tmp_path / "s.png")
    texts = {t.get_text() for t in figures["s.png"].axes[0].texts}
    assert {"0/5", "4/5", "5/5"} <= texts  # the normal MPC's bar has height 0


def test_desired_and_realized_forces_differ_in_the_normal_row(figures, tmp_path) -> None:
    from robustgait.artifacts import Group as G
    from robustgait.plots.a1 import a1_plots

    t = np.arange(0.0, 3.0, 0.01)
    f = np.zeros((t.size, 4, 3))
    f[:, :, 2] = 30.0
    g = G(data={"t": t, "f_des": f, "f_real": f + 1.0, "contact": np.ones((t.size, 4)),
                "com": np.zeros((t.size, 3)), "x_srb": np.zeros((t.size, 12))},
          attrs={"survived": True})  # fmt: skip
    a1_plots({"normal": g}, tmp_path, "flat")
    lines = figures["a1-flat-forces.png"].axes[0].get_lines()
    styles = {(str(ln.get_color()), ln.get_linestyle()) for ln in lines}
    assert len(lines) == 2 and len(styles) == 2


def test_the_stagewise_norms_have_a_y_label(figures, tmp_path, spec) -> None:
    from robustgait.plots.synthesis import stagewise_plot

    st = np.linspace(0.5, 2.0, 60)
    syn = Group(groups={n: Group(data={"stagewise_norm_sq": st}, attrs={"mu": 1.0})
                        for n in ("h2", "hinf")})  # fmt: skip
    write_artifact(tmp_path / "synth.h5", "synth", spec, syn)
    stagewise_plot(tmp_path)
    assert figures["stagewise_norms.png"].axes[0].get_ylabel()
