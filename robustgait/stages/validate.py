"""Stage ``validate``: the robust law (eq. 22) against the normal MPC in closed loop.

Plants: ``srb`` (the nonlinear template, :mod:`robustgait.validation.srb`) and ``a1`` (the
full-order robot in MuJoCo, :mod:`robustgait.validation.a1`). Modes:

- a single run per controller: ``validate/<plant>-<scenario>.h5``;
- ``sweep="peak"``: the largest survivable push per controller and axis (bisection to
  +-2 N): ``validate/<plant>-<scenario>-sweep.h5``;
- ``trials=N``: N seeded trials per controller (paired seeds), success rates with Wilson 95 %
  intervals: ``validate/<plant>-<scenario>-trials.h5``, rewritten atomically after every
  completed round, so an interrupted batch leaves the last complete write intact.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Literal

import numpy as np

from robustgait.artifacts import Group, write_artifact
from robustgait.control.robust_law import RobustLaw
from robustgait.spec import GaitSpec, SpecError
from robustgait.validation.campaign import margin_sweep, trial_batch
from robustgait.validation.laws import load_laws, upstream_paths
from robustgait.validation.metrics import wilson_interval

Plant = Literal["srb", "a1"]
SWEEP_HI_FACTOR = 3.0  # the sweep's upper bracket: 3x the scenario's peak (at least 100 N)


class ValidateError(RuntimeError):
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
    suffix = {"single": "", "sweep": "-sweep", "trials": "-trials"}[mode]
    return Path(out_dir) / "validate" / f"{plant}-{scenario}{suffix}.h5"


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
    on_trial: Callable[[int, int], None] = lambda _d, _n: None,
) -> tuple[Path, Group]:
    """Run the requested validation and write its artifact; returns (path, root group)."""
    scenario = spec.scenario(scenario_name)
    if trials is not None and trials < 1:
        raise SpecError(f"--trials {trials}: need at least one trial per controller")
    if sweep not in (None, "peak"):
        raise SpecError(f"--sweep {sweep}: the only sweep is 'peak'")
    if sweep and scenario.kind != "push":
        raise SpecError(
            f"--sweep peak needs a push scenario; '{scenario_name}' is a {scenario.kind}"
        )
    if trials and scenario.kind != "random_force":
        raise SpecError(f"--trials needs a random_force scenario; '{scenario_name}' is not one")
    if plant == "srb" and (video is not None or viewer):
        raise ValidateError("--video and --viewer render the MuJoCo robot: use --plant a1")
    if plant == "a1" and (sweep or trials):
        raise ValidateError("sweeps and trial batches run on the template: use --plant srb")
    laws, arts = load_laws(spec, out_dir, controllers, spec_arg)
    inputs = list(upstream_paths(out_dir, controllers).values())
    z0 = arts["gait"]["z_aug"][0]
    if sweep:
        return _sweep(spec, out_dir, plant, scenario_name, laws, z0, inputs, progress)
    if trials:
        return _trials(
            spec, out_dir, plant, scenario_name, laws, z0, inputs, trials, seed, progress, on_trial
        )
    root = _root(spec, plant, scenario_name, "single")
    if plant == "a1" and spec.a1.orbit == "measured" and set(laws) - {"normal"}:
        from robustgait.validation.a1 import measured_orbit

        progress("measuring the A1's own limit cycle under the normal MPC (a1.orbit)")
        zero = RobustLaw.zero(arts["gait"]["z_aug"], arts["gait"]["contact"])
        Zm = measured_orbit(spec, zero)
        root.data["orbit_measured"] = Zm
        laws = {
            n: (law if n == "normal" else replace(law, Z_star=Zm[:, : law.n]))
            for n, law in laws.items()
        }
    root.attrs["a1_orbit"] = spec.a1.orbit if plant == "a1" else "template"
    for name, law in laws.items():
        progress(f"{plant} {scenario_name}: {name}")
        if plant == "srb":
            from robustgait.validation.srb import run_srb_trial

            log = run_srb_trial(spec, scenario, law, z0)
        else:
            from robustgait.validation.a1 import run_a1_trial

            vid = None if video is None else video.with_name(f"{video.stem}-{name}{video.suffix}")
            log = run_a1_trial(spec, scenario, law, video=vid, viewer=viewer)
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


def _trials(spec, out_dir, plant, scenario_name, laws, z0, inputs, n, seed, progress, on_trial):
    sc = spec.scenario(scenario_name)
    seeds = list(range(seed, seed + n))
    path = output_path(out_dir, plant, scenario_name, "trials")
    results: dict[str, dict[int, object]] = {name: {} for name in laws}
    total = n * len(laws)
    done = 0
    root = _root(spec, plant, scenario_name, "trials")

    def write(complete: bool) -> None:
        root.attrs.update({"trials_requested": n, "first_seed": seed, "complete": complete})
        root.groups = {}
        for name, res in results.items():
            ok = [res[s] for s in seeds if s in res]
            k = sum(o.survived for o in ok)
            g = Group()
            if ok:
                lo, hi = wilson_interval(k, len(ok))
                g.attrs.update(
                    {"success_rate": k / len(ok), "ci_low": lo, "ci_high": hi, "trials": len(ok)}
                )
            g.data = {
                "seeds": np.array([o.seed for o in ok], dtype=int),
                "survived": np.array([o.survived for o in ok], dtype=bool),
                "failure_time_s": np.array([o.failure_time_s for o in ok]),
                "max_abs_y_m": np.array([o.max_abs_y_m for o in ok]),
            }
            root.groups[name] = g
        write_artifact(path, "validate", spec, root, inputs)

    for o in trial_batch(spec, sc, laws, z0, seeds):
        results[o.controller][o.seed] = o
        done += 1
        on_trial(done, total)
        if done % len(laws) == 0 or done == total:
            write(done == total)
    for name in laws:
        g = root.groups[name]
        progress(
            f"  {name:6s} success {g.attrs['success_rate']:.2f} "
            f"[{g.attrs['ci_low']:.2f}, {g.attrs['ci_high']:.2f}] over {g.attrs['trials']} trials"
        )
    return path, root
