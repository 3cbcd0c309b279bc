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
