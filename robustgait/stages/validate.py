"""Stage ``validate``: the robust law (eq. 22) against the normal MPC in closed loop.

``run(spec, request, upstream, io) -> ValidateResult``, pure like the other stages: the
pipeline (:func:`robustgait.pipeline.run_validate`) reads the upstream artifacts, writes the
artifact, the records, the calibration JSON and the figures; a campaign gets them through the
:class:`CampaignIO` the pipeline hands in (record stores, an artifact sink, the executor), so
this module opens no file.

Plants: ``srb`` (the nonlinear template, :mod:`robustgait.validation.srb`) and ``a1`` (the
full-order robot in MuJoCo, :mod:`robustgait.validation.a1`). Modes
(:class:`~robustgait.validation.request.ValidateRequest`):

- ``single``: a run per controller (``validate/<plant>-<scenario>.h5``);
- ``sweep``: the largest survivable push per controller and axis (bisection to +-2 N):
  ``validate/<plant>-<scenario>-sweep.h5``;
- ``trials``: a paired campaign of N seeds per controller on either plant
  (:mod:`robustgait.validation.campaign`): one record per finished trial (resumed
  automatically by the same command), and the statistics in
  ``validate/<plant>-<scenario>-trials.h5`` (:mod:`robustgait.validation.report`), rewritten
  as trials finish; ``calibrate`` first bisects the magnitude for the normal MPC's success in
  20-60 % and runs the campaign there (``-trials-calibrated``).

Every artifact records the sector of the certificate (``v_max_N``, ``sector_min``,
``certified_raw_v_N`` = v_max_N / sector_min) and the largest raw robust term a synthesized law
asked for; beyond the certified size the progress channel says so once.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace
from typing import Protocol

import numpy as np

from robustgait.artifacts import Artifact, Group
from robustgait.control.robust_law import RobustLaw
from robustgait.spec import GaitSpec, Scenario
from robustgait.validation.campaign import (
    CALIBRATION_BAND,
    Calibration,
    Plan,
    calibrate,
    margin_sweep,
    run_campaign,
)
from robustgait.validation.executors import Executor
from robustgait.validation.laws import SYNTHESIZED, laws_from_artifacts, upstream_stages
from robustgait.validation.records import RecordStore
from robustgait.validation.report import campaign_group, sector_attrs, summary_lines
from robustgait.validation.request import ValidateRequest
from robustgait.validation.runner import FALL_WINDOW_S, magnitude_field, raw_term_peaks
from robustgait.validation.snapshot import inputs_group, records_data

__all__ = ["CampaignIO", "ValidateResult", "run", "upstream"]

SWEEP_HI_FACTOR = 3.0  # the sweep's upper bracket: 3x the scenario's peak (at least 100 N)
REWRITE_EVERY_S = 2.0  # a running campaign rewrites its artifact at most this often
CALIBRATION_SEED_OFFSET = 1_000_000  # calibration seeds, disjoint from the campaign's

Progress = Callable[[str], None]
OnTrial = Callable[..., None]


class CampaignIO(Protocol):
    """What a campaign needs from the pipeline (which owns every file)."""

    model_sha256: str  # of --model's MJCF (campaign key), or OWN_MODEL
    model_attrs: dict[str, str]  # model_path and model_sha256 of the file read (provenance)

    def store(self, mode: str, key: dict[str, object]) -> RecordStore:
        """The record store of the campaign artifact ``mode`` ('trials', 'trials-calibrated')."""

    def calibration_store(self, magnitude: float, key: dict[str, object]) -> RecordStore:
        """The record store of one calibration magnitude."""

    def record_folder(self, mode: str) -> str:
        """Where ``mode``'s records are, relative to its artifact (recorded in it)."""

    def publish(self, mode: str, root: Group) -> None:
        """Write the campaign artifact ``mode`` (atomically)."""

    def save_calibration(self, cal: Calibration) -> None: ...

    def load_calibration(self) -> Calibration | None: ...

    def executor(self) -> Executor: ...


@dataclass(frozen=True)
class ValidateResult:
    """The artifact's mode ('single', 'sweep', 'trials', 'trials-calibrated') and root group."""

    mode: str
    root: Group


def upstream(request: ValidateRequest) -> tuple[str, ...]:
    """The upstream artifacts the request's controllers are built from."""
    return upstream_stages(request.controllers)


def _root(spec: GaitSpec, request: ValidateRequest, mode: str) -> Group:
    sc = spec.scenario(request.scenario)
    return Group(
        attrs={
            "plant": request.plant,
            "scenario": request.scenario,
            "scenario_json": json.dumps(sc.model_dump(mode="json"), sort_keys=True),
            "mode": mode,
            "feedback": spec.validation.feedback,
            "position_feedback": spec.validation.position_feedback,
        }
    )


def _warn_sector(root: Group, progress: Progress) -> None:
    a = root.attrs
    if not a.get("raw_exceeds_certificate"):
        return
    walking = a.get("max_raw_v_N_before_fall", math.nan)
    if math.isnan(walking):
        where = ""
    elif a.get("raw_exceeds_certificate_before_fall"):
        where = f" ({walking:.1f} N outside the last {FALL_WINDOW_S:g} s of a failure)"
    else:
        where = (
            f" (only in the last {FALL_WINDOW_S:g} s of a failure, where the robot falls: "
            f"{walking:.1f} N before)"
        )
    progress(
        f"WARNING: a synthesized law's raw robust term reached {a['max_raw_v_N']:.1f} N{where}, "
        f"beyond v_max_N / sector_min = {a['certified_raw_v_N']:.1f} N: the certificate "
        "does not cover these runs; lower synth.sector_min or raise validate.v_max_N"
    )


def run(
    spec: GaitSpec,
    request: ValidateRequest,
    upstream: Mapping[str, Artifact],
    io: CampaignIO | None = None,
    progress: Progress = lambda _m: None,
    on_trial: OnTrial = lambda _label, _rec, _recs, _total: None,
) -> ValidateResult:
    """Run the request on the laws built from ``upstream``; ``io`` is needed by campaigns.

    ``on_trial(label, record, records, total)`` is called as campaign trials finish
    (``record`` None once at the start, with the records already stored).
    """
    sc = request.check(spec)
    laws = laws_from_artifacts(spec, upstream, request.controllers)
    z0 = upstream["gait"]["z_aug"][0]
    if request.mode == "sweep":
        result = _sweep(spec, request, sc, laws, z0, progress)
    else:
        extra: dict[str, np.ndarray] = {}
        if request.plant == "a1" and spec.a1.orbit == "measured" and set(laws) - {"normal"}:
            from robustgait.validation.a1 import measured_orbit

            progress("measuring the A1's own limit cycle under the normal MPC (a1.orbit)")
            gait = upstream["gait"]
            zero = RobustLaw.zero(gait["z_aug"], gait["contact"])
            Zm = measured_orbit(spec, zero, model_path=request.model_path)
            extra["orbit_measured"] = Zm
            laws = {
                n: (law if n == "normal" else replace(law, Z_star=Zm[:, : law.n]))
                for n, law in laws.items()
            }
        if request.campaign:
            if io is None:
                raise TypeError("a campaign needs the pipeline's CampaignIO")
            result = _trials(spec, request, sc, laws, z0, extra, io, progress, on_trial)
        else:
            model_attrs = {} if io is None else io.model_attrs
            result = _single(spec, request, sc, laws, z0, extra, model_attrs, progress)
    _warn_sector(result.root, progress)
    return result


def _single(spec, request, sc: Scenario, laws, z0, extra, model_attrs, progress):
    plant, name = request.plant, request.scenario
    root = _root(spec, request, "single")
    root.data.update(extra)
    root.groups["inputs"] = inputs_group(
        spec, plant, name, laws, z0, [sc.seed], math.nan, model_attrs, request.model_path,
        scenario_json=root.attrs["scenario_json"], command=request.command,
    )  # fmt: skip
    root.attrs["a1_orbit"] = spec.a1.orbit if plant == "a1" else "template"
    raw = walking = 0.0
    for c, law in laws.items():
        progress(f"{plant} {name}: {c}")
        if plant == "srb":
            from robustgait.validation.srb import run_srb_trial

            log = run_srb_trial(spec, sc, law, z0)
            law_on = 0.0
        else:
            from pathlib import Path

            from robustgait.validation.a1 import run_a1_trial

            video = request.video
            vid = None if video is None else Path(video)
            vid = None if vid is None else vid.with_name(f"{vid.stem}-{c}{vid.suffix}")
            log = run_a1_trial(
                spec, sc, law, video=vid, video_size=request.frame_size, viewer=request.viewer,
                model_path=request.model_path,
            )  # fmt: skip
            if vid is not None:
                progress(f"  wrote {vid}")
            law_on = spec.a1.law_start_s
        a = log.attrs
        why = "" if a["survived"] else f" (t = {a['failure_time_s']:.2f} s: {a['failure_reason']})"
        progress(f"  survived {a['survived']}{why}, max |y err| {a['max_abs_y_m']:.3f} m")
        g = root.groups[c] = log.to_group()
        peak, before_fall = raw_term_peaks(law, log, law_on)
        g.attrs.update(max_raw_v_N=peak, max_raw_v_N_before_fall=before_fall)
        if c in SYNTHESIZED:
            raw, walking = max(raw, peak), max(walking, before_fall)
    root.attrs.update(sector_attrs(spec, raw, walking))
    return ValidateResult("single", root)


def _sweep(spec, request, sc: Scenario, laws, z0, progress) -> ValidateResult:
    hi = max(100.0, SWEEP_HI_FACTOR * sc.peak_N)
    progress(f"margin sweep: {len(laws)} controllers x 2 axes, bisection on [0, {hi:.0f}] N")

    def done(r):
        progress(f"  {r.controller:6s} axis {r.axis}: margin {r.margin_N:.1f} N")

    results = margin_sweep(spec, sc, laws, z0, hi, done)
    root = _root(spec, request, "sweep")
    root.attrs["margin_tol_N"] = 2.0
    raw = 0.0
    for name in laws:
        g = Group()
        for r in (r for r in results if r.controller == name):
            g.attrs[f"margin_N_{r.axis}"] = r.margin_N
            g.data[f"evaluations_{r.axis}"] = np.array(r.evaluations, dtype=float)
            g.attrs["max_raw_v_N"] = max(g.attrs.get("max_raw_v_N", 0.0), r.max_raw_v_N)
        g.attrs["margin_N"] = g.attrs[f"margin_N_{sc.axis}"]
        if name in SYNTHESIZED:
            raw = max(raw, g.attrs["max_raw_v_N"])
        root.groups[name] = g
    root.attrs.update(sector_attrs(spec, raw))
    return ValidateResult("sweep", root)


def _trials(spec, request, sc, laws, z0, extra, io: CampaignIO, progress, on_trial):
    """A paired, resumable campaign (validation.campaign)."""
    plant, name, n, seed = request.plant, request.scenario, request.trials, request.seed
    fld = magnitude_field(sc)
    paper = float(getattr(sc, fld))
    law_on = spec.a1.law_start_s + spec.a1.law_ramp_s if plant == "a1" else 0.0
    model = request.model_path
    sha = io.model_sha256
    executor = io.executor()
    try:
        calibration = None
        if request.calibrate:
            k = request.calibrate_trials
            first = CALIBRATION_SEED_OFFSET + seed
            cal_plan = Plan(
                spec, plant, name, {"normal": laws["normal"]}, z0, list(range(first, first + k)),
                paper, model, sha,
            )  # fmt: skip
            progress(
                f"calibrating {fld} on {k} seeds for the normal MPC's success "
                f"in {CALIBRATION_BAND[0]:.0%}-{CALIBRATION_BAND[1]:.0%} ({executor.name}, "
                f"{executor.workers} workers)"
            )
            calibration = calibrate(
                cal_plan,
                io.calibration_store,
                executor,
                on_eval=lambda m, kk, nn: progress(f"  {fld} = {m:g}: normal {kk}/{nn}"),
                on_record=lambda rec, recs: on_trial("calibration", rec, recs, k),
            )
            io.save_calibration(calibration)
            progress(
                f"  calibrated {fld} = {calibration.magnitude:g} (normal success "
                f"{calibration.rate:.0%}{'' if calibration.in_band else ', outside the band'})"
            )
        else:
            calibration = io.load_calibration()
        magnitude = calibration.magnitude if request.calibrate else paper
        mode = "trials-calibrated" if request.calibrate else "trials"
        plan = Plan(spec, plant, name, laws, z0, list(range(seed, seed + n)), magnitude, model, sha)
        store = io.store(mode, plan.key())
        progress(
            f"{plant} {name}: {n} paired seeds from {seed} x {len(laws)} controllers at "
            f"{fld} = {magnitude:g}, {executor.name} with {executor.workers} workers; records "
            f"in {store.folder}"
        )
        last = [-math.inf]
        inputs = inputs_group(
            spec, plant, name, plan.laws, z0, plan.seeds, magnitude, io.model_attrs, model,
            command=request.command,
        )  # fmt: skip

        def write(records) -> Group:
            root = campaign_group(
                plan, records, record_folder=io.record_folder(mode), paper_magnitude=paper,
                calibration=calibration, executor=executor.name, workers=executor.workers,
                law_on_s=law_on,
            )  # fmt: skip
            root.data.update(extra)
            root.groups["inputs"] = inputs
            root.data["records_json"] = records_data(records.values())
            io.publish(mode, root)
            last[0] = time.monotonic()
            return root

        def on_record(rec, records) -> None:
            on_trial("trials", rec, records, n * len(laws))
            if rec is None or time.monotonic() - last[0] > REWRITE_EVERY_S:
                write(records)

        records = run_campaign(plan, store, executor, on_record)
        root = write(records)
    finally:
        executor.close()
    for line in summary_lines(root):
        progress(line)
    return ValidateResult(mode, root)
