"""Run an artifact's trials again from its own inputs and compare them field by field
(``robustgait replay``).

A validate artifact carries everything its trials read (:mod:`robustgait.validation.snapshot`):
:func:`open_replay` reads it back; :func:`replay_trials` re-runs campaign trials (the same
:func:`~robustgait.validation.runner.run_trial`, on the artifact's laws, seeds, magnitude and
model) and compares each record with the stored one, every outcome field NaN-aware (the wall
time aside); :func:`replay_single` re-runs a single run's controllers and compares the logged
trajectory, every dataset bit for bit. When something differs, :func:`environment_changes`
names what differs between the artifact's environment and today's, in the order that most
often explains it: the commit, a dependency version, the BLAS kernel, the model.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from robustgait.artifacts import Group, load
from robustgait.errors import UserError
from robustgait.spec import Scenario
from robustgait.validation.runner import OUTCOME_FIELDS, TrialRecord, TrialTask, nan_safe, run_trial
from robustgait.validation.snapshot import TrialInputs, environment, read_inputs, read_records

__all__ = [
    "Difference",
    "Replay",
    "ReplayError",
    "environment_changes",
    "open_replay",
    "replay_single",
    "replay_trials",
]

COMPARED = (*OUTCOME_FIELDS, "weights", "law_sha256")  # what a replayed record must repeat
OUTCOME_ATTRS = ("survived", "failure_time_s", "failure_reason", "max_abs_y_m")  # single runs


class ReplayError(UserError, ValueError):
    """An artifact that cannot be replayed, or a seed or controller it does not hold."""


@dataclass(frozen=True)
class Replay:
    """A validate artifact opened for replay: its mode, inputs and stored outcomes."""

    path: Path
    mode: str  # 'trials' (a campaign) or 'single'
    inputs: TrialInputs
    root: Group
    records: dict[tuple[str, int], TrialRecord]

    @property
    def controllers(self) -> list[str]:
        return list(self.inputs.plan.laws)


@dataclass(frozen=True)
class Difference:
    """One field of one replayed trial that differs from the artifact."""

    controller: str
    seed: int
    field: str
    stored: object
    now: object

    def line(self) -> str:
        return f"{self.controller} seed {self.seed}: {self.field} {self.stored!r} -> {self.now!r}"


def open_replay(path: Path) -> Replay:
    """The artifact at ``path``, or one line naming why it cannot be replayed."""
    path = Path(path)
    try:
        root = load(path).root
    except UserError as exc:
        raise ReplayError(str(exc)) from None
    schema = str(root.attrs.get("schema", ""))
    if schema != "robustgait/validate":
        what = f"a '{schema}' artifact" if schema else "not a robustgait artifact"
        raise ReplayError(f"{path}: {what}; replay reads a validate artifact (validate/*.h5)")
    mode = str(root.attrs.get("mode", ""))
    if mode not in ("trials", "single"):
        raise ReplayError(f"{path}: a '{mode}' artifact; replay re-runs campaigns and single runs")
    if "inputs" not in root.groups:
        raise ReplayError(
            f"{path} was written before artifacts kept their trials' inputs; run its validate "
            "command again to replay it"
        )
    try:
        inputs = read_inputs(root.groups["inputs"])
        records = read_records(root.data["records_json"]) if mode == "trials" else {}
    except (KeyError, ValueError, TypeError) as exc:
        raise ReplayError(f"{path}: its inputs do not read ({type(exc).__name__}: {exc})") from None
    return Replay(path, mode, inputs, root, records)


def chosen(
    replay: Replay, controllers: Iterable[str] | None, seeds: int | None, seed: int | None
) -> tuple[list[str], list[int]]:
    """The controllers and seeds to replay (all of them by default): ``seeds`` the first K of
    the artifact's, ``seed`` one of them; ReplayError for one it does not hold."""
    ran = replay.controllers
    names = list(controllers) if controllers else ran
    for c in names:
        if c not in ran:
            raise ReplayError(f"{replay.path} did not run '{c}' (it ran {', '.join(ran)})")
    held = sorted({s for (_c, s) in replay.records}) if replay.mode == "trials" else []
    held = held or list(replay.inputs.plan.seeds)
    if seed is not None:
        if seed not in held:
            span = f"{held[0]}-{held[-1]}" if held else "none"
            raise ReplayError(f"{replay.path} holds no trial of seed {seed} (its seeds: {span})")
        return names, [seed]
    if seeds is not None:
        if seeds < 1:
            raise ReplayError(f"--seeds must be at least 1 (got {seeds})")
        return names, held[:seeds]
    return names, held


def environment_changes(inputs: TrialInputs) -> list[str]:
    """What differs between the artifact's environment and today's, most telling first: the
    commit, the dependency versions, the BLAS kernel, the model file; empty when nothing
    does."""
    then, now = inputs.environment, environment()
    out = []
    if then.get("commit") != now["commit"]:
        out.append(f"commit: {then.get('commit')} (artifact) -> {now['commit']} (now)")
    old_v, new_v = then.get("dependency_versions", {}), now["dependency_versions"]
    for name in sorted(set(old_v) | set(new_v)):
        if old_v.get(name) != new_v.get(name):
            out.append(f"{name}: {old_v.get(name)} (artifact) -> {new_v.get(name)} (now)")
    for key, label in (("blas_kernel", "BLAS kernel"), ("python", "Python")):
        if then.get(key) != now[key]:
            out.append(f"{label}: {then.get(key)} (artifact) -> {now[key]} (now)")
    model = _model_change(inputs)
    if model:
        out.append(model)
    return out


def _model_change(inputs: TrialInputs) -> str:
    """One line when the model the trials read now is not the one the artifact ran."""
    p = inputs.plan
    if p.plant != "a1":
        return ""
    from robustgait.validation.robot import model_provenance

    now = model_provenance(p.spec, p.plant, p.model_path).get("model_sha256", "")
    if now == inputs.model_sha256:
        return ""
    return (
        f"model: {inputs.model_file} sha256 {inputs.model_sha256[:12]} (artifact) -> "
        f"{now[:12] or 'missing'} (now)"
    )


def record_differences(stored: TrialRecord, now: TrialRecord) -> list[Difference]:
    """The fields of :data:`COMPARED` in which ``now`` differs from ``stored`` (a record
    written before records named their law is not compared on it)."""
    out = []
    for f in COMPARED:
        a, b = getattr(stored, f), getattr(now, f)
        if f == "law_sha256" and not a:
            continue
        if nan_safe(a) != nan_safe(b):
            out.append(Difference(stored.controller, stored.seed, f, a, b))
    return out


def replay_trials(
    replay: Replay,
    controllers: list[str],
    seeds: list[int],
    map_unordered: Callable | None = None,
    on_trial: Callable[[TrialRecord, list[Difference]], None] = lambda _r, _d: None,
) -> list[Difference]:
    """Re-run the campaign trials (controller, seed) and compare each with its record.

    ``map_unordered(fn, tasks, key)`` is an executor's (:mod:`robustgait.validation.executors`;
    None: one after the other in this process)."""
    p = replay.inputs.plan
    plan = replace(p, laws={c: p.laws[c] for c in controllers}, seeds=seeds)
    tasks = [t for t in plan.tasks() if t.key in replay.records]
    run = map_unordered or (lambda fn, ts, _key: map(fn, ts))
    out: list[Difference] = []
    for rec in run(run_trial, tasks, _task_key):
        diffs = record_differences(replay.records[rec.key], rec)
        on_trial(rec, diffs)
        out += diffs
    return out


def _task_key(t: TrialTask) -> str:
    return f"replay-{t.controller}-s{t.seed}"


def replay_single(
    replay: Replay,
    controllers: list[str],
    on_trial: Callable[[str, list[Difference]], None] = lambda _c, _d: None,
) -> list[Difference]:
    """Re-run a single run's controllers and compare every logged dataset and the outcome."""
    p = replay.inputs.plan
    sc = Scenario.model_validate(json.loads(replay.inputs.scenario_json))
    out: list[Difference] = []
    for c in controllers:
        if p.plant == "srb":
            from robustgait.validation.srb import run_srb_trial

            log = run_srb_trial(p.spec, sc, p.laws[c], p.z0)
        else:
            from robustgait.validation.a1 import run_a1_trial

            log = run_a1_trial(p.spec, sc, p.laws[c], model_path=p.model_path)
        diffs = log_differences(c, sc.seed, replay.root.groups[c], log.to_group())
        on_trial(c, diffs)
        out += diffs
    return out


def log_differences(controller: str, seed: int, stored: Group, now: Group) -> list[Difference]:
    """Every dataset (bit for bit, NaN equal to NaN) and outcome attribute that differs."""
    out = []
    for name in sorted(set(stored.data) | set(now.data)):
        a, b = stored.data.get(name), now.data.get(name)
        if a is None or b is None:
            out.append(Difference(controller, seed, name, a is not None, b is not None))
            continue
        a, b = np.asarray(a), np.asarray(b)
        nan_ok = a.dtype.kind in "fc" and b.dtype.kind in "fc"
        if a.shape != b.shape or not np.array_equal(a, b, equal_nan=nan_ok):
            where = "shape" if a.shape != b.shape else f"{int(np.sum(a != b))} entries"
            out.append(Difference(controller, seed, name, f"{a.shape}", where))
    for name in OUTCOME_ATTRS:
        a, b = stored.attrs.get(name), now.attrs.get(name)
        if nan_safe(_plain(a)) != nan_safe(_plain(b)):
            out.append(Difference(controller, seed, name, _plain(a), _plain(b)))
    return out


def _plain(v: object) -> object:
    """A stored attribute as a Python value (bytes as text, numpy scalars as Python)."""
    if isinstance(v, bytes | np.bytes_):
        return v.decode()
    return v.item() if isinstance(v, np.generic) else v
