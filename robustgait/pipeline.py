"""Runs stages: reads upstream artifacts (checked), calls the stage, writes atomically, plots.

The stage modules (``robustgait.stages.*``) are pure: ``run(spec, upstream, progress) ->
Group``, and ``validate.run(spec, request, upstream, io) -> ValidateResult``. Everything
about files lives here, in :mod:`robustgait.artifacts` and in the one atomic writer
:mod:`robustgait.files`; a campaign reaches its record stores, its artifact and its
calibration through :class:`CampaignFiles`.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable
from pathlib import Path
from types import ModuleType

import numpy as np

from robustgait import plots
from robustgait.artifacts import (
    Artifact,
    ArtifactError,
    Group,
    is_current,
    load,
    read_artifact,
    write_artifact,
)
from robustgait.assemble import apply_design
from robustgait.control.robust_law import RobustLaw
from robustgait.files import write_text_atomic
from robustgait.plots.validation import validation_plots
from robustgait.spec import (
    GaitSpec,
    canonical_json,
    first_names,
    one_scenario,
    spec_differences,
    spec_sha256,
)
from robustgait.stages import floquet, gait, linearize, synth, tune
from robustgait.stages import validate as validate_stage
from robustgait.validation.campaign import OWN_MODEL, Calibration, campaign_spec_sha256
from robustgait.validation.executors import Executor, make_executor
from robustgait.validation.laws import (
    CONTROLLERS,
    RMPC_CONTROLLERS,
    laws_from_artifacts,
    upstream_stages,
)
from robustgait.validation.records import RecordStore
from robustgait.validation.request import ValidateRequest
from robustgait.validation.robot import model_provenance

STAGES: dict[str, ModuleType] = {
    "tune": tune,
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


class EvaluationCache:
    """The ``tune`` stage's evaluations by key, one JSON file each in ``<out>/tune-cache/``
    (a damaged file counts as missing and is rewritten)."""

    def __init__(self, folder: Path) -> None:
        self.folder = Path(folder)

    def get(self, key: str) -> dict | None:
        p = self.folder / f"{key}.json"
        try:
            return json.loads(p.read_text())
        except (OSError, ValueError):
            return None

    def put(self, key: str, record: dict) -> None:
        write_text_atomic(self.folder / f"{key}.json", json.dumps(record, sort_keys=True))


def resolved_spec(spec: GaitSpec, out_dir: Path, spec_arg: str = "SPEC") -> GaitSpec:
    """The spec every stage after ``tune`` uses: with ``tune.search``, the spec with the design
    that ``tune.h5`` chose; otherwise the spec itself."""
    if not spec.tune.search:
        return spec
    art = read_artifact(artifact_path(out_dir, "tune"), "tune", spec, spec_arg)
    return apply_design(spec, tune.chosen_design(art))


def _stage_spec(stage: str, spec: GaitSpec, resolved: GaitSpec) -> GaitSpec:
    """The spec an artifact of ``stage`` is made from and checked against."""
    return spec if stage == "tune" else resolved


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
    rs = spec if stage == "tune" else resolved_spec(spec, out_dir, spec_arg)
    upstream = {
        u: read_artifact(p, u, _stage_spec(u, spec, rs), spec_arg)
        for u, p in zip(mod.UPSTREAM, inputs, strict=True)
    }
    t0 = time.perf_counter()
    if stage == "tune":
        group = mod.run(spec, upstream, progress, EvaluationCache(Path(out_dir) / "tune-cache"))
    else:
        group = mod.run(rs, upstream, progress)
    group.attrs["wall_time_s"] = time.perf_counter() - t0
    path = write_artifact(artifact_path(out_dir, stage), stage, rs, group, inputs)
    for png in plots.for_stage(stage, Path(out_dir)):
        progress(f"wrote {png}")
    return path


def stale_stages(spec: GaitSpec, out_dir: Path) -> list[str]:
    """Stages whose artifact is missing or stale; everything after a stale stage is stale."""
    out: list[str] = []
    rs = spec
    for stage in ORDER:
        if out or not is_current(artifact_path(out_dir, stage), stage, rs):
            out.append(stage)
        elif stage == "tune":
            rs = resolved_spec(spec, out_dir)
    return out


def run_pipeline(
    spec: GaitSpec,
    out_dir: Path,
    force: bool = False,
    spec_arg: str = "SPEC",
    progress: Callable[[str], None] = lambda _m: None,
) -> list[tuple[str, str, float]]:
    """Every stage that is missing or stale (all with ``force``), in order. A spec of another
    robot (``[model]``) is first checked against its MJCF (one line, nothing written)."""
    if not spec.model.builtin:
        from robustgait.validation.robot import spec_robot

        spec_robot(spec)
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


# ---------------------------------------------------------------------------------------
# validate
def validate_path(out_dir: Path, plant: str, scenario: str, mode: str = "single") -> Path:
    """``validate/<plant>-<scenario><suffix>`` of an artifact mode (or the calibration)."""
    suffix = {
        "single": "",
        "sweep": "-sweep",
        "trials": "-trials",
        "trials-calibrated": "-trials-calibrated",
        "calibration": "-calibration",
    }[mode]
    ext = ".json" if mode == "calibration" else ".h5"
    return Path(out_dir) / "validate" / f"{plant}-{scenario}{suffix}{ext}"


def upstream_path(spec: GaitSpec, out_dir: Path, stage: str) -> Path:
    """The file of an upstream stage: ``<stage>.h5``, or the weights of ``rmpc2``/``rmpc3``
    (seed ``rmpc.seed``, :func:`rmpc_path`)."""
    if stage in RMPC_CONTROLLERS:
        return rmpc_path(out_dir, RMPC_CONTROLLERS[stage], spec.rmpc.seed)
    return artifact_path(out_dir, stage)


def read_upstream(
    spec: GaitSpec, out_dir: Path, stages: tuple[str, ...], spec_arg: str = "SPEC"
) -> dict[str, Artifact]:
    """The checked artifacts ``stages`` of ``out_dir`` (``rmpc2``, ``rmpc3``: the weights
    artifact of seed ``rmpc.seed``, :func:`rmpc_path`)."""
    out = {}
    for s in stages:
        if s in RMPC_CONTROLLERS:
            out[s] = _read_rmpc(spec, out_dir, RMPC_CONTROLLERS[s], spec_arg)
        else:
            out[s] = read_artifact(upstream_path(spec, out_dir, s), s, spec, spec_arg)
    return out


def load_laws(
    spec: GaitSpec, out_dir: Path, controllers: tuple[str, ...], spec_arg: str = "SPEC"
) -> tuple[dict[str, RobustLaw], dict[str, Artifact]]:
    """RobustLaw per controller from the artifacts of ``out_dir``, and those artifacts."""
    rs = resolved_spec(spec, out_dir, spec_arg)
    arts = read_upstream(rs, out_dir, upstream_stages(controllers), spec_arg)
    return laws_from_artifacts(rs, arts, controllers), arts


class CampaignFiles:
    """The files of one campaign (:class:`robustgait.stages.validate.CampaignIO`)."""

    def __init__(
        self,
        spec: GaitSpec,
        out_dir: Path,
        request: ValidateRequest,
        inputs: list[Path],
        warn: Callable[[str], None] = lambda _m: None,
    ) -> None:
        self.spec, self.out_dir, self.request, self.inputs = spec, out_dir, request, inputs
        self.warn = warn  # one line per damaged record or calibration set aside
        self.model_attrs = model_provenance(spec, request.plant, request.model_path)
        own = self.model_attrs.get("model_path", "built-in").startswith("built-in")
        self.model_sha256 = OWN_MODEL if own else self.model_attrs["model_sha256"]

    def path(self, mode: str) -> Path:
        return validate_path(self.out_dir, self.request.plant, self.request.scenario, mode)

    def store(self, mode: str, key: dict[str, object]) -> RecordStore:
        about = {"spec": one_scenario(json.loads(canonical_json(self.spec)), self.request.scenario)}
        inputs = tuple(Path(p).name for p in self.inputs)
        folder = self.path(mode).with_suffix("")
        return RecordStore(folder, key, self.warn, about, inputs, rekey=campaign_spec_sha256)

    def calibration_store(self, magnitude: float, key: dict[str, object]) -> RecordStore:
        folder = self.path("calibration").with_suffix("") / f"m{magnitude:.6g}"
        return RecordStore(folder, key, self.warn)

    def record_folder(self, mode: str) -> str:
        p = self.path(mode)
        return os.path.relpath(p.with_suffix(""), p.parent)

    def publish(self, mode: str, root: Group) -> None:
        root.attrs.update(self.model_attrs)
        write_artifact(self.path(mode), "validate", self.spec, root, self.inputs)

    def save_calibration(self, cal: Calibration) -> None:
        write_text_atomic(self.path("calibration"), cal.to_json())

    def load_calibration(self) -> Calibration | None:
        p = self.path("calibration")
        if not p.exists():
            return None
        try:
            return Calibration.from_json(p.read_text())
        except (ValueError, TypeError, KeyError, UnicodeDecodeError) as exc:
            aside = p.with_suffix(".damaged.json")
            os.replace(p, aside)
            self.warn(f"warning: damaged calibration {p} ({type(exc).__name__}) moved to "
                      f"{aside}; the calibration runs again")  # fmt: skip
            return None

    def executor(self) -> Executor:
        r = self.request
        return make_executor(r.workers, r.scheduler, r.cluster)


class OverwriteError(ArtifactError):
    """A single validate run would replace the artifact of a run with other inputs."""


def check_overwrite(path: Path, spec: GaitSpec, request: ValidateRequest, files) -> None:
    """Refuse to replace the single-run (or sweep) artifact ``path`` when it holds a run with
    other inputs: another resolved spec (other scenarios aside), ``--model`` or controllers.

    A damaged file, or one of the same inputs, is replaced. :class:`OverwriteError` names up
    to four differing inputs.
    """
    if not Path(path).is_file():
        return
    try:
        old = load(path)
    except ArtifactError:
        return
    sc = request.scenario
    diffs = spec_differences(
        one_scenario(json.loads(str(old.attrs.get("spec_json", "")) or "{}"), sc),
        one_scenario(json.loads(canonical_json(spec)), sc),
    )
    sha = files.model_attrs.get("model_sha256")
    if old.attrs.get("model_sha256", sha) != sha:
        diffs.append("--model")
    ran = sorted(set(old.root.groups) & set(CONTROLLERS))
    if ran and ran != sorted(request.controllers):
        diffs.append(f"--controller ({','.join(ran)} before)")
    if diffs:
        raise OverwriteError(
            f"{path} holds a run with other inputs ({first_names(diffs)}); pass --force "
            "to replace it, or move it away first to keep it"
        )


def run_validate(
    spec: GaitSpec,
    out_dir: Path,
    request: ValidateRequest,
    spec_arg: str = "SPEC",
    progress: Callable[[str], None] = lambda _m: None,
    on_trial: Callable[..., None] = lambda _label, _rec, _recs, _total: None,
    force: bool = False,
) -> tuple[Path, Group]:
    """Check the request, read its upstream, run the validate stage, write its artifact and
    figures; returns the artifact's path and root group. A single run or sweep does not
    replace the artifact of a run with other inputs unless ``force`` (:func:`check_overwrite`).
    """
    spec = resolved_spec(spec, out_dir, spec_arg)
    request.check(spec)  # one line before any work
    if request.plant == "a1" and (request.model_path is not None or not spec.model.builtin):
        from robustgait.validation.robot import spec_robot

        spec_robot(spec, request.model_path)  # the MJCF's checks and [robot]: one line first
    stages = validate_stage.upstream(request)
    inputs = [upstream_path(spec, out_dir, s) for s in stages]
    upstream = read_upstream(spec, out_dir, stages, spec_arg)
    files = CampaignFiles(spec, out_dir, request, inputs, progress)
    if not request.campaign and not force:
        mode = "sweep" if request.mode == "sweep" else "single"
        check_overwrite(files.path(mode), spec, request, files)
    t0 = time.perf_counter()
    result = validate_stage.run(spec, request, upstream, files, progress, on_trial)
    path = files.path(result.mode)
    if not request.campaign:  # a campaign publishes its artifact as it goes
        result.root.attrs["wall_time_s"] = time.perf_counter() - t0
        result.root.attrs.update(files.model_attrs)
        write_artifact(path, "validate", spec, result.root, inputs)
    for png in validation_plots(path, result.root):
        progress(f"wrote {png}")
    return path, result.root


# --- the RL-based robust MPC's vertex network ---------------------------------------------
def rmpc_path(out_dir: Path, p: int, seed: int) -> Path:
    """The weights artifact of the network with ``p`` vertices trained with ``seed``."""
    return Path(out_dir) / f"rmpc{p}-seed{seed}.h5"


def _read_rmpc(spec: GaitSpec, out_dir: Path, p: int, spec_arg: str = "SPEC") -> Artifact:
    """The weights artifact of ``rmpc<p>`` (seed ``rmpc.seed``), checked against the resolved
    ``spec`` (``[rmpc]``, the gait, MPC, WBC and loop sections) and the schema version."""
    path = rmpc_path(out_dir, p, spec.rmpc.seed)
    remake = f"robustgait train-rmpc {spec_arg} --vertices {p} --seed {spec.rmpc.seed}"
    return read_artifact(path, "rmpc", spec, spec_arg, remake)


def train_rmpc(
    spec: GaitSpec,
    out_dir: Path,
    p: int,
    spec_arg: str = "SPEC",
    progress: Callable[[int, int, object], None] = lambda *_a: None,
) -> Path:
    """Train (or resume) the vertex network of ``rmpc<p>`` on the A1 loop and write its
    weights artifact (:mod:`robustgait.learning.train`)."""
    from robustgait.learning.train import train
    from robustgait.plots.rmpc import learning_curve_png
    from robustgait.validation.laws import weights_group

    rs = resolved_spec(spec, out_dir, spec_arg)
    gait_art = read_artifact(artifact_path(out_dir, "gait"), "gait", rs, spec_arg)
    folder = Path(out_dir) / f"rmpc{p}-seed{spec.rmpc.seed}"
    length = {"total_timesteps": 1, "checkpoint_every_steps": 1}  # the key omits the length
    key = spec_sha256(rs.model_copy(update={"rmpc": rs.rmpc.model_copy(update=length)}), "rmpc")
    net, curve, budget = train(rs, gait_art["z_aug"], gait_art["contact"], p, folder, progress,
                               learning_curve_png, key=f"p{p} {key}")  # fmt: skip
    group = weights_group(net, {"seed": spec.rmpc.seed, "budget_json": json.dumps(budget)})
    group.data.update({
        "curve_steps": np.asarray(curve.steps, dtype=np.int64),
        "curve_returns": np.asarray(curve.returns),
        "curve_lengths_s": np.asarray(curve.lengths_s),
        "curve_failed": np.asarray(curve.failed, dtype=bool),
    })  # fmt: skip
    path = write_artifact(rmpc_path(out_dir, p, spec.rmpc.seed), "rmpc", rs, group,
                          [artifact_path(out_dir, "gait")])  # fmt: skip
    learning_curve_png(curve, path.with_suffix(".png"))
    return path
