"""The campaign artifact's content and its printed summary, built from the trial records.

``validate/<plant>-<scenario>-trials[-calibrated].h5`` (rewritten atomically while the
campaign runs, so it is always readable and says how far it got):

root attributes
    ``mode = 'trials'``, ``plant``, ``scenario``, ``scenario_json``, ``magnitude_field``,
    ``magnitude`` (what these trials ran at), ``paper_magnitude`` (the spec's value),
    ``calibrated_magnitude`` and ``calibration_json`` (nan / '' without a calibration),
    ``force_start_s`` (the fair start), ``trials_requested``, ``first_seed``,
    ``trials_done`` (all controllers), ``complete``, ``record_folder`` (relative to the file),
    ``executor``, ``workers``, ``controllers_json``, and the sector of the certificate
    (:func:`sector_attrs`: ``v_max_N``, ``sector_min``, ``certified_raw_v_N``, ``max_raw_v_N``,
    ``raw_exceeds_certificate``);
root datasets
    ``seeds`` (n,), ``done`` (n_controllers, n) bool: which (controller, seed) trials are
    recorded (rows in ``controllers_json`` order);
one group per controller
    datasets over its done seeds, ascending: ``seeds``, ``survived``, ``failure_time_s``
    (nan: survived), ``distance_m``, ``simulated_s``, ``max_abs_y_m``, ``wall_s``; push
    scenarios add ``trace_t_s``, ``trace_com_y_m``, ``trace_com_z_m`` (trials x samples, nan
    padded; Fig. 11); attributes ``trials``, ``successes``, ``success_rate``, ``ci_low``,
    ``ci_high`` (Wilson 95 %), ``failure_tally_json`` (reasons grouped, numbers as ranges: count),
    ``failure_reasons_json`` (per seed), ``median_failure_time_s``, ``median_failure_distance_m``,
    ``max_raw_v_N``; ``survival_grid`` and ``survival_fraction`` (Fig. 10, :func:`survival`:
    the fraction of trials still going against distance on terrain, else against time);
    a robust controller has a subgroup ``vs_normal`` with ``both``, ``only_robust``,
    ``only_normal``, ``neither``, ``pairs`` and ``mcnemar_p`` (exact, two-sided).
"""

from __future__ import annotations

import json
import math

import numpy as np

from robustgait.artifacts import Group
from robustgait.assemble import force_start_s
from robustgait.validation.laws import SYNTHESIZED
from robustgait.validation.runner import TrialRecord, magnitude_field, reason_tally
from robustgait.validation.stats import paired_counts, success, survival_curve

__all__ = ["campaign_group", "sector_attrs", "summary_lines", "survival"]

CURVE_POINTS = 200  # samples of each survival curve (Fig. 10)


def _padded(rows: list[list[float]]) -> np.ndarray:
    width = max((len(r) for r in rows), default=0)
    out = np.full((len(rows), width), np.nan)
    for i, r in enumerate(rows):
        out[i, : len(r)] = r
    return out


def _controller_group(recs: list[TrialRecord], push: bool) -> Group:
    s = success(r.survived for r in recs)
    failed = [r for r in recs if not r.survived]
    g = Group()
    g.data = {
        "seeds": np.array([r.seed for r in recs], dtype=int),
        "survived": np.array([r.survived for r in recs], dtype=bool),
        "failure_time_s": np.array([r.failure_time_s for r in recs], dtype=float),
        "distance_m": np.array([r.distance_m for r in recs], dtype=float),
        "simulated_s": np.array([r.simulated_s for r in recs], dtype=float),
        "max_abs_y_m": np.array([r.max_abs_y_m for r in recs], dtype=float),
        "wall_s": np.array([r.wall_s for r in recs], dtype=float),
    }
    g.units = {k: "s" for k in ("failure_time_s", "simulated_s", "wall_s")}
    g.units.update(distance_m="m", max_abs_y_m="m")
    if push:
        g.data["trace_t_s"] = _padded([r.trace_t_s for r in recs])
        g.data["trace_com_y_m"] = _padded([r.trace_com_y_m for r in recs])
        g.data["trace_com_z_m"] = _padded([r.trace_com_z_m for r in recs])
        g.units.update(trace_t_s="s", trace_com_y_m="m", trace_com_z_m="m")
    g.attrs = {
        "trials": s.n,
        "successes": s.k,
        "success_rate": s.rate,
        "ci_low": s.ci_low,
        "ci_high": s.ci_high,
        "failure_tally_json": json.dumps(reason_tally(r.failure_reason for r in recs)),
        "failure_reasons_json": json.dumps({str(r.seed): r.failure_reason for r in failed}),
        "median_failure_time_s": float(np.median([r.failure_time_s for r in failed]))
        if failed
        else math.nan,
        "median_failure_distance_m": float(np.median([r.distance_m for r in failed]))
        if failed
        else math.nan,
    }
    return g


def sector_attrs(
    spec, max_raw_v_N: float, before_fall_N: float | None = None
) -> dict[str, object]:
    """What the certificate of a saturation-aware synthesis covers, and what the laws asked for.

    ``synth.sector_min`` claims the certificate holds for raw robust terms up to ``v_max_N /
    sector_min`` (the size limit scales a larger term by less than sector_min);
    ``raw_exceeds_certificate`` says a synthesized law's raw term went beyond that. A campaign
    also gives ``max_raw_v_N_before_fall``, the peak outside the last
    :data:`~robustgait.validation.runner.FALL_WINDOW_S` of each failure (nan for records
    written before it existed), and ``raw_exceeds_certificate_before_fall``.
    """
    v_max, beta = spec.validation.v_max_N, spec.synth.sector_min
    out: dict[str, object] = {
        "v_max_N": v_max,
        "sector_min": beta,
        "certified_raw_v_N": v_max / beta,
        "max_raw_v_N": max_raw_v_N,
        "raw_exceeds_certificate": bool(max_raw_v_N > v_max / beta),
    }
    if before_fall_N is not None:
        out["max_raw_v_N_before_fall"] = before_fall_N
        out["raw_exceeds_certificate_before_fall"] = bool(before_fall_N > v_max / beta)
    return out


def survival(recs: list[TrialRecord], terrain: bool, terrain_length_m: float):
    """(grid, fraction) of Fig. 10: trials still going against distance (terrain) or time."""
    if not recs:
        return np.zeros(0), np.zeros(0)
    if terrain:
        full = float(terrain_length_m)
        end = np.array([r.distance_m for r in recs], dtype=float)
    else:
        full = float(np.nanmax(np.array([r.simulated_s for r in recs], dtype=float)))
        end = np.array([r.failure_time_s for r in recs], dtype=float)
    grid = np.linspace(0.0, full, CURVE_POINTS)
    return grid, survival_curve(end, np.array([r.survived for r in recs], dtype=bool), grid, full)


def campaign_group(
    plan,
    records: dict[tuple[str, int], TrialRecord],
    *,
    record_folder: str,
    paper_magnitude: float,
    calibration=None,
    executor: str = "",
    workers: int = 0,
    law_on_s: float = 0.0,
) -> Group:
    """The root group of the campaign artifact (module docstring) from ``records``."""
    sc = plan.scenario
    names = list(plan.laws)
    seeds = list(plan.seeds)
    done = np.array([[(c, s) in records for s in seeds] for c in names], dtype=bool)
    root = Group(
        attrs={
            "plant": plan.plant,
            "scenario": plan.scenario_name,
            "scenario_json": json.dumps(sc.model_dump(mode="json"), sort_keys=True),
            "mode": "trials",
            "magnitude_field": magnitude_field(sc),
            "magnitude": plan.magnitude,
            "paper_magnitude": paper_magnitude,
            "calibrated_magnitude": math.nan if calibration is None else calibration.magnitude,
            "calibration_json": "" if calibration is None else calibration.to_json(),
            "force_start_s": force_start_s(sc, law_on_s),
            "terrain_length_m": sc.terrain_length_m if sc.terrain else math.nan,
            "trials_requested": len(seeds),
            "first_seed": seeds[0],
            "trials_done": int(done.sum()),
            "complete": bool(done.all()),
            "record_folder": record_folder,
            "executor": executor,
            "workers": workers,
            "controllers_json": json.dumps(names),
            "feedback": plan.spec.validation.feedback,
            "position_feedback": plan.spec.validation.position_feedback,
        },
        data={"seeds": np.array(seeds, dtype=int), "done": done},
    )
    by_ctrl = {
        c: sorted((r for r in records.values() if r.controller == c), key=lambda r: r.seed)
        for c in names
    }
    synthesized: list[float] = []  # the synthesized laws' per-trial peaks, and before a fall
    walking: list[float] = []
    for c in names:
        g = root.groups[c] = _controller_group(by_ctrl[c], sc.kind == "push")
        grid, frac = survival(by_ctrl[c], sc.terrain, sc.terrain_length_m)
        g.data.update(survival_grid=grid, survival_fraction=frac)
        g.units["survival_grid"] = "m" if sc.terrain else "s"
        peaks = [r.max_raw_v_N for r in by_ctrl[c] if not math.isnan(r.max_raw_v_N)]
        g.attrs["max_raw_v_N"] = max(peaks, default=math.nan)
        before = [b for r in by_ctrl[c] if not math.isnan(b := r.max_raw_v_N_before_fall)]
        g.attrs["max_raw_v_N_before_fall"] = max(before, default=math.nan)
        if c in SYNTHESIZED:
            synthesized += peaks
            walking += before
    raw, walk = max(synthesized, default=0.0), max(walking, default=math.nan)
    root.attrs.update(sector_attrs(plan.spec, raw, walk))
    if "normal" in names:
        normal = {r.seed: r.survived for r in by_ctrl["normal"]}
        for c in names:
            if c == "normal":
                continue
            p = paired_counts(c, {r.seed: r.survived for r in by_ctrl[c]}, normal)
            root.groups[c].groups["vs_normal"] = Group(
                attrs={
                    "both": p.both,
                    "only_robust": p.only_robust,
                    "only_normal": p.only_normal,
                    "neither": p.neither,
                    "pairs": p.pairs,
                    "mcnemar_p": p.mcnemar_p,
                }
            )
    return root


def _has_force(root: Group) -> bool:
    return json.loads(root.attrs["scenario_json"])["kind"] != "none"


TALLY_SHOWN = 3  # failure reasons printed per controller; the rest are counted


def summary_lines(root: Group) -> list[str]:
    """The printed statistics of a campaign artifact's root group."""
    a = root.attrs
    unit = "m" if a["magnitude_field"] == "terrain_block_height_m" else "N"
    cal = a["calibrated_magnitude"]
    lines = [
        f"{a['plant']} {a['scenario']}: {a['magnitude_field']} = {a['magnitude']:g} {unit} "
        f"(spec {a['paper_magnitude']:g} {unit}"
        + (f", calibrated {cal:g} {unit})" if not math.isnan(cal) else ")")
        + (f", forces from t = {a['force_start_s']:g} s" if _has_force(root) else "")
        + f", {a['trials_done']} of "
        f"{a['trials_requested'] * len(json.loads(a['controllers_json']))} trials done"
    ]
    for c in json.loads(a["controllers_json"]):
        g = root.groups[c].attrs
        if not g["trials"]:
            continue
        line = (
            f"  {c:6s} {g['successes']:4d}/{g['trials']:<4d} success {g['success_rate']:.3f} "
            f"[{g['ci_low']:.3f}, {g['ci_high']:.3f}]"
        )
        vs = root.groups[c].groups.get("vs_normal")
        if vs is not None:
            v = vs.attrs
            line += (
                f"  vs normal: both {v['both']}, only {c} {v['only_robust']}, only normal "
                f"{v['only_normal']}, neither {v['neither']}, McNemar p = {v['mcnemar_p']:.3g}"
            )
        lines.append(line)
        tally = json.loads(g["failure_tally_json"])
        if tally:
            top = "; ".join(f"{k} x{n}" for k, n in list(tally.items())[:TALLY_SHOWN])
            if len(tally) > TALLY_SHOWN:
                rest = sum(list(tally.values())[TALLY_SHOWN:])
                top += f"; {len(tally) - TALLY_SHOWN} more reasons x{rest} (see failure_tally_json)"
            lines.append(
                f"         failures (median at {g['median_failure_time_s']:.2f} s, "
                f"{g['median_failure_distance_m']:.2f} m): {top}"
            )
    return lines
