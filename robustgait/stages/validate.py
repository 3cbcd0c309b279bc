"""Stage ``validate``: the robust law (eq. 22) against the normal MPC in closed loop.

Plants: ``srb`` (the nonlinear template, :mod:`robustgait.validation.srb`) and ``a1`` (the
full-order robot in MuJoCo, :mod:`robustgait.validation.a1`). Modes:

- a single run per controller: ``validate/<plant>-<scenario>.h5``;
- ``sweep="peak"``: the largest survivable push per controller and axis (bisection to
  +-2 N): ``validate/<plant>-<scenario>-sweep.h5``;
- ``trials=N``: a paired campaign of N seeds per controller on either plant
  (:mod:`robustgait.validation.campaign`): one record file per finished trial in
  ``validate/<plant>-<scenario>-trials/`` (resumed automatically by the same command), and
  the statistics in ``validate/<plant>-<scenario>-trials.h5``
  (:mod:`robustgait.validation.report`), rewritten atomically as trials finish;
  ``calibrate=True`` first bisects the magnitude for the normal MPC's success in 20-60 %
  (``-calibration.json``) and runs the campaign there (``-trials-calibrated``).
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Literal

import numpy as np

from robustgait.artifacts import Group, write_artifact
from robustgait.control.robust_law import RobustLaw
from robustgait.errors import UserError
from robustgait.files import write_text_atomic
from robustgait.spec import GaitSpec, SpecError
from robustgait.validation.campaign import (
    CALIBRATION_BAND,
    Calibration,
    Plan,
    calibrate,
    margin_sweep,
    run_campaign,
)
from robustgait.validation.executors import make_executor
from robustgait.validation.laws import load_laws, upstream_paths
from robustgait.validation.records import RecordStore
from robustgait.validation.report import campaign_group, summary_lines
from robustgait.validation.runner import magnitude_field

Plant = Literal["srb", "a1"]
SWEEP_HI_FACTOR = 3.0  # the sweep's upper bracket: 3x the scenario's peak (at least 100 N)
REWRITE_EVERY_S = 2.0  # a running campaign rewrites its artifact at most this often
CALIBRATION_SEED_OFFSET = 1_000_000  # calibration seeds, disjoint from the campaign's


class ValidateError(UserError, RuntimeError):
    """A validation request that cannot run; the message names the fix."""


def _root(spec: GaitSpec, plant: str, scenario_name: str, mode: str) -> Group:
    sc = spec.scenario(scenario_name)
    return Group(
        attrs={
            "plant": plant,
            "scenario": scenario_name,
            "scenario_json": json.dumps(sc.model_dump(mode="json"), sort_keys=True),
            "mode": mode,
            "feedback": spec.validation.feedback,
            "position_feedback": spec.validation.position_feedback,
            "v_max_N": spec.validation.v_max_N,
        }
    )


def output_path(out_dir: Path, plant: str, scenario: str, mode: str = "single") -> Path:
    suffix = {
        "single": "",
        "sweep": "-sweep",
        "trials": "-trials",
        "trials-calibrated": "-trials-calibrated",
        "calibration": "-calibration",
    }[mode]
    ext = ".json" if mode == "calibration" else ".h5"
    return Path(out_dir) / "validate" / f"{plant}-{scenario}{suffix}{ext}"


@dataclass(frozen=True)
class CampaignOptions:
    """How a trial campaign runs (CLI options; none of them changes an outcome)."""

    workers: int | None = None
    scheduler: str | None = None
    cluster: str | None = None
    calibrate: bool = False
    calibrate_trials: int = 10
    model_path: str | None = None
    extra_data: dict = field(default_factory=dict)


def run_validate(
    spec: GaitSpec,
    out_dir: Path,
    plant: Plant,
    scenario_name: str,
    controllers: tuple[str, ...],
    *,
    spec_arg: str = "SPEC",
    sweep: str | None = None,
    trials: int | None = None,
    seed: int = 0,
    video: Path | None = None,
    viewer: bool = False,
    progress: Callable[[str], None] = lambda _m: None,
    on_trial: Callable[..., None] = lambda _label, _rec, _recs, _total: None,
    campaign: CampaignOptions | None = None,
) -> tuple[Path, Group]:
    """Run the requested validation and write its artifact; returns (path, root group).

    ``on_trial(label, record, records, total)`` is called as campaign trials finish
    (``record`` None once at the start, with the records already on disk).
    """
    campaign = CampaignOptions() if campaign is None else campaign
    scenario = spec.scenario(scenario_name)
    if trials is not None and trials < 1:
        raise SpecError(f"--trials {trials}: need at least one trial per controller")
    if sweep not in (None, "peak"):
        raise SpecError(f"--sweep {sweep}: the only sweep is 'peak'")
    if sweep and scenario.kind != "push":
        raise SpecError(
            f"--sweep peak needs a push scenario; '{scenario_name}' is a {scenario.kind}"
        )
    if trials:
        _check_campaign(spec, plant, scenario_name, controllers, campaign)
        if video is not None or viewer:
            raise ValidateError("--video and --viewer show one run: drop --trials to use them")
    if plant == "srb" and (video is not None or viewer):
        raise ValidateError("--video and --viewer render the MuJoCo robot: use --plant a1")
    if plant == "a1" and sweep:
        raise ValidateError("margin sweeps run on the template: use --plant srb")
    if campaign.model_path and plant != "a1":
        raise ValidateError("--model is an MJCF of the A1: use it with --plant a1")
    if plant == "srb" and scenario.terrain:
        raise ValidateError(f"'{scenario_name}' has block terrain, which only the A1 has")
    if plant == "a1" and campaign.model_path:
        from robustgait.sim.a1 import load_scene

        load_scene(campaign.model_path)  # a missing file or name: one line, before any work
    laws, arts = load_laws(spec, out_dir, controllers, spec_arg)
    inputs = list(upstream_paths(out_dir, controllers).values())
    z0 = arts["gait"]["z_aug"][0]
    if sweep:
        return _sweep(spec, out_dir, plant, scenario_name, laws, z0, inputs, progress)
    extra: dict[str, np.ndarray] = {}
    if plant == "a1" and spec.a1.orbit == "measured" and set(laws) - {"normal"}:
        from robustgait.validation.a1 import measured_orbit

        progress("measuring the A1's own limit cycle under the normal MPC (a1.orbit)")
        zero = RobustLaw.zero(arts["gait"]["z_aug"], arts["gait"]["contact"])
        Zm = measured_orbit(spec, zero)
        extra["orbit_measured"] = Zm
        laws = {
            n: (law if n == "normal" else replace(law, Z_star=Zm[:, : law.n]))
            for n, law in laws.items()
        }
    if trials:
        opts = replace(campaign, extra_data=extra)
        return _trials(
            spec, out_dir, plant, scenario_name, laws, z0, inputs, trials, seed, progress,
            on_trial, opts,
        )
    root = _root(spec, plant, scenario_name, "single")
    root.data.update(extra)
    root.attrs["a1_orbit"] = spec.a1.orbit if plant == "a1" else "template"
    for name, law in laws.items():
        progress(f"{plant} {scenario_name}: {name}")
        if plant == "srb":
            from robustgait.validation.srb import run_srb_trial

            log = run_srb_trial(spec, scenario, law, z0)
        else:
            from robustgait.validation.a1 import run_a1_trial

            vid = None if video is None else video.with_name(f"{video.stem}-{name}{video.suffix}")
            log = run_a1_trial(
                spec, scenario, law, video=vid, viewer=viewer, model_path=campaign.model_path
            )
        a = log.attrs
        progress(
            f"  survived {a['survived']}"
            + (
                ""
                if a["survived"]
                else f" (t = {a['failure_time_s']:.2f} s: {a['failure_reason']})"
            )
            + f", max |y err| {a['max_abs_y_m']:.3f} m"
        )
        root.groups[name] = log.to_group()
    path = write_artifact(
        output_path(out_dir, plant, scenario_name), "validate", spec, root, inputs
    )
    return path, root


def _check_campaign(spec, plant, scenario_name, controllers, c: CampaignOptions) -> None:
    """One-line errors for a campaign that cannot run, before any work is done."""
    sc = spec.scenario(scenario_name)
    try:
        magnitude_field(sc)
    except ValueError as exc:
        raise ValidateError(f"--trials with '{scenario_name}': {exc}") from None
    if c.workers is not None and c.workers < 1:
        raise SpecError(f"--workers {c.workers}: need at least one worker")
    if c.calibrate and "normal" not in controllers:
        raise ValidateError("--calibrate sets the difficulty for the normal MPC: include it")
    if c.calibrate and c.calibrate_trials < 1:
        raise SpecError(f"--calibrate-trials {c.calibrate_trials}: need at least one trial")


def _sweep(spec, out_dir, plant, scenario_name, laws, z0, inputs, progress):
    sc = spec.scenario(scenario_name)
    hi = max(100.0, SWEEP_HI_FACTOR * sc.peak_N)
    progress(f"margin sweep: {len(laws)} controllers x 2 axes, bisection on [0, {hi:.0f}] N")

    def done(r):
        progress(f"  {r.controller:6s} axis {r.axis}: margin {r.margin_N:.1f} N")

    results = margin_sweep(spec, sc, laws, z0, hi, done)
    root = _root(spec, plant, scenario_name, "sweep")
    root.attrs["margin_tol_N"] = 2.0
    for name in laws:
        g = Group()
        for r in (r for r in results if r.controller == name):
            g.attrs[f"margin_N_{r.axis}"] = r.margin_N
            g.data[f"evaluations_{r.axis}"] = np.array(r.evaluations, dtype=float)
        g.attrs["margin_N"] = g.attrs[f"margin_N_{sc.axis}"]
        root.groups[name] = g
    path = write_artifact(
        output_path(out_dir, plant, scenario_name, "sweep"), "validate", spec, root, inputs
    )
    return path, root


def _trials(spec, out_dir, plant, scenario_name, laws, z0, inputs, n, seed, progress, on_trial, c):
    """A paired, resumable campaign (validation.campaign); ``c`` holds the campaign options."""
    sc = spec.scenario(scenario_name)
    fld = magnitude_field(sc)
    paper = float(getattr(sc, fld))
    law_on = spec.a1.law_start_s + spec.a1.law_ramp_s if plant == "a1" else 0.0
    executor = make_executor(c.workers, c.scheduler, c.cluster)
    cal_path = output_path(out_dir, plant, scenario_name, "calibration")
    try:
        calibration = None
        if c.calibrate:
            cal_plan = Plan(
                spec, plant, scenario_name, {"normal": laws["normal"]}, z0,
                list(range(CALIBRATION_SEED_OFFSET + seed,
                           CALIBRATION_SEED_OFFSET + seed + c.calibrate_trials)),
                paper, c.model_path,
            )
            progress(
                f"calibrating {fld} on {c.calibrate_trials} seeds for the normal MPC's success "
                f"in {CALIBRATION_BAND[0]:.0%}-{CALIBRATION_BAND[1]:.0%} ({executor.name}, "
                f"{executor.workers} workers)"
            )
            calibration = calibrate(
                cal_plan,
                cal_path.with_suffix(""),
                executor,
                on_eval=lambda m, k, nn: progress(f"  {fld} = {m:g}: normal {k}/{nn}"),
                on_record=lambda rec, recs: on_trial("calibration", rec, recs, c.calibrate_trials),
            )
            write_text_atomic(cal_path, calibration.to_json())
            progress(
                f"  calibrated {fld} = {calibration.magnitude:g} (normal success "
                f"{calibration.rate:.0%}{'' if calibration.in_band else ', outside the band'})"
            )
        elif cal_path.exists():
            calibration = Calibration.from_json(cal_path.read_text())
        magnitude = calibration.magnitude if c.calibrate else paper
        mode = "trials-calibrated" if c.calibrate else "trials"
        path = output_path(out_dir, plant, scenario_name, mode)
        folder = path.with_suffix("")
        plan = Plan(
            spec, plant, scenario_name, laws, z0, list(range(seed, seed + n)), magnitude,
            c.model_path,
        )
        store = RecordStore(folder, plan.key())
        progress(
            f"{plant} {scenario_name}: {n} paired seeds from {seed} x {len(laws)} controllers at "
            f"{fld} = {magnitude:g}, {executor.name} with {executor.workers} workers; records "
            f"in {folder}"
        )
        last = [-math.inf]

        def write(records) -> Group:
            root = campaign_group(
                plan, records, artifact_path=path, record_folder=folder, paper_magnitude=paper,
                calibration=calibration, executor=executor.name, workers=executor.workers,
                law_on_s=law_on,
            )
            if "orbit_measured" in c.extra_data:
                root.data["orbit_measured"] = c.extra_data["orbit_measured"]
            write_artifact(path, "validate", spec, root, inputs)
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
    return path, root
