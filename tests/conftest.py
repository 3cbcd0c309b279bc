"""Shared fixtures: the default gait's orbit and linearization, computed once per session."""

from __future__ import annotations

from pathlib import Path

import pytest

from robustgait.spec import GaitSpec, load_spec

ROOT = Path(__file__).resolve().parents[1]
PAPER_SPEC = ROOT / "gaits" / "paper" / "trot_0p5.toml"
TUNED_SPEC = ROOT / "gaits" / "trot_0p5.toml"


#: Fixtures that run the whole synthesis pipeline (``robustgait run``, about 25 s once per
#: session): a test that needs one is slow, and ``make test-fast`` (``-m "not slow"``) skips it.
PIPELINE_FIXTURES = ("pipeline", "ra_pipeline")


def pytest_collection_modifyitems(config, items) -> None:
    for item in items:
        if any(f in getattr(item, "fixturenames", ()) for f in PIPELINE_FIXTURES):
            item.add_marker(pytest.mark.slow)


@pytest.fixture(scope="session")
def spec() -> GaitSpec:
    return load_spec(PAPER_SPEC)


@pytest.fixture(scope="session")
def loop(spec):
    from robustgait.assemble import template_loop

    return template_loop(spec)


@pytest.fixture(scope="session")
def orbit(spec, loop):
    from robustgait.analysis.orbit import find_orbit
    from robustgait.assemble import orbit_settings

    return find_orbit(loop, orbit_settings(spec))


@pytest.fixture(scope="session")
def exact_lin(loop, orbit):
    from robustgait.analysis.jacobians import exact_linearization

    return exact_linearization(loop, orbit.Z, [s.qp for s in orbit.solutions])


@pytest.fixture(scope="session")
def pipeline(tmp_path_factory) -> Path:
    """Every synthesis artifact of the default gait, made once by `robustgait run`."""
    from typer.testing import CliRunner

    from robustgait.cli import app

    out = tmp_path_factory.mktemp("art")
    r = CliRunner().invoke(app, ["run", str(PAPER_SPEC), "--out", str(out)])
    assert r.exit_code == 0, r.output
    return out


@pytest.fixture(scope="session")
def campaign(pipeline, tmp_path_factory) -> Path:
    """A 3-seed template campaign of the four controllers (1.5 s trials), in a copy of the
    pipeline folder: its artifact."""
    import shutil

    from typer.testing import CliRunner

    from robustgait.cli import app

    out = tmp_path_factory.mktemp("campaign") / "art"
    shutil.copytree(pipeline, out, ignore=shutil.ignore_patterns("validate"))
    r = CliRunner().invoke(app, [
        "validate", str(PAPER_SPEC), "--out", str(out), "--scenario", "random_force",
        "--trials", "3", "--workers", "1", "--set", "scenarios.random_force.duration_s=1.5",
    ])  # fmt: skip
    assert r.exit_code == 0, r.output
    return out / "validate" / "srb-random_force-trials.h5"
