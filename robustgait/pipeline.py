"""Runs stages: reads upstream artifacts (checked), calls the stage, writes atomically, plots.

The stage modules (``robustgait.stages.*``) are pure: ``run(spec, upstream, progress) ->
Group``. Everything about files lives here and in :mod:`robustgait.artifacts`.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from types import ModuleType

from robustgait import plots
from robustgait.artifacts import is_current, read_artifact, write_artifact
from robustgait.spec import GaitSpec
from robustgait.stages import floquet, gait, linearize, synth

STAGES: dict[str, ModuleType] = {
    "gait": gait,
    "linearize": linearize,
    "floquet": floquet,
    "synth": synth,
}
ORDER: tuple[str, ...] = tuple(STAGES)


def default_out_dir(spec: GaitSpec) -> Path:
    return Path("artifacts") / spec.name


def artifact_path(out_dir: Path, stage: str) -> Path:
    return Path(out_dir) / f"{stage}.h5"


def run_stage(
    stage: str,
    spec: GaitSpec,
    out_dir: Path,
    spec_arg: str = "SPEC",
    progress: Callable[[str], None] = lambda _m: None,
) -> Path:
    """Run one stage: check its inputs, compute, write the artifact and its plots."""
    mod = STAGES[stage]
    inputs = [artifact_path(out_dir, u) for u in mod.UPSTREAM]
    upstream = {
        u: read_artifact(p, u, spec, spec_arg) for u, p in zip(mod.UPSTREAM, inputs, strict=True)
    }
    t0 = time.perf_counter()
    group = mod.run(spec, upstream, progress)
    group.attrs["wall_time_s"] = time.perf_counter() - t0
    path = write_artifact(artifact_path(out_dir, stage), stage, spec, group, inputs)
    for png in plots.for_stage(stage, Path(out_dir)):
        progress(f"wrote {png}")
    return path


def stale_stages(spec: GaitSpec, out_dir: Path) -> list[str]:
    """Stages whose artifact is missing or stale; everything after a stale stage is stale."""
    out: list[str] = []
    for stage in ORDER:
        if out or not is_current(artifact_path(out_dir, stage), stage, spec):
            out.append(stage)
    return out


def run_pipeline(
    spec: GaitSpec,
    out_dir: Path,
    force: bool = False,
    spec_arg: str = "SPEC",
    progress: Callable[[str], None] = lambda _m: None,
) -> list[tuple[str, str, float]]:
    """Every stage that is missing or stale (all with ``force``), in order."""
    todo = list(ORDER) if force else stale_stages(spec, out_dir)
    report = []
    for stage in ORDER:
        if stage not in todo:
            report.append((stage, "current", 0.0))
            continue
        progress(f"[{stage}]")
        t0 = time.perf_counter()
        run_stage(stage, spec, out_dir, spec_arg, progress)
        report.append((stage, "ran", time.perf_counter() - t0))
    return report
