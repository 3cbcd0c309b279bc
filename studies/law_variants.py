"""A synthesized law, scaled or without its spring, re-run on a campaign's seeds (an ablation).

    .venv/bin/python studies/law_variants.py artifacts/f5_tuned --controller h2 --scale 0.1 \\
        --seeds 0:200 --out artifacts/ablations/h2_x0.1.h5
    .venv/bin/python studies/law_variants.py artifacts/f5_tuned --controller h2 --no-spring \\
        --seeds 0:550 --out artifacts/ablations/h2_nospring.h5

FOLDER holds one campaign (``validate/a1-<scenario>-trials/campaign.json``) and the upstream
artifacts it ran with; the trials use the spec, scenario and magnitude its manifest stores.
``--scale`` multiplies K; ``--no-spring`` feeds the law ``(I - T T0)(z - z*_k)`` instead of
``z - z*_k``: the common horizontal translation of the COM and the footholds
(:func:`robustgait.model.invariance.generators`) is taken out, so the law's spring to the
absolute reference goes and the rest of the gain stays (a law whose MPC tracks an absolute
position; a re-anchored MPC's law has no spring to remove). The size limit ``validate.v_max_N``
is the campaign's. Each trial appends one JSON line to ``OUT.jsonl`` (a rerun skips the seeds
there); at the end ``OUT`` gets one group, ``seeds`` and ``survived``, which
``studies/compare.py`` reads as ``OUT:<label>``. Not a pipeline stage: no certificate covers a
scaled or projected law.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

import h5py
import numpy as np

from robustgait.artifacts import ArtifactError, load
from robustgait.assemble import layered_config
from robustgait.files import write_atomic
from robustgait.model.invariance import lift, selection
from robustgait.spec import GaitSpec
from robustgait.validation.a1 import run_a1_trial
from robustgait.validation.laws import laws_from_artifacts
from robustgait.validation.runner import trial_scenario


def without_spring(n: int) -> np.ndarray:
    """(n, n): I - T T0 = R S (:func:`~robustgait.model.invariance.lift` times
    :func:`~robustgait.model.invariance.selection`), the error without the common horizontal
    translation of the COM and the footholds, so that ``K R S T = 0``."""
    return lift(n) @ selection(n)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("folder", type=Path)
    ap.add_argument("--controller", default="h2")
    ap.add_argument("--scale", type=float, default=1.0)
    ap.add_argument("--no-spring", action="store_true")
    ap.add_argument("--seeds", default="0:100", help="FIRST:END (END excluded)")
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--label", default=None, help="the group's name (default: the controller)")
    a = ap.parse_args()
    manifests = sorted(a.folder.glob("validate/a1-*-trials/campaign.json"))
    if len(manifests) != 1:
        raise SystemExit(
            f"{a.folder} holds {len(manifests)} A1 campaigns (validate/a1-*-trials/campaign.json)"
            "; give a folder with exactly one, beside the artifacts it ran with"
        )
    manifest = manifests[0]
    m = json.loads(manifest.read_text())
    spec = GaitSpec.model_validate(m["about"]["spec"])
    try:
        arts = {s: load(a.folder / f"{s}.h5") for s in ("gait", "floquet", "synth")}
    except ArtifactError as exc:
        raise SystemExit(f"{exc}") from None
    law = laws_from_artifacts(spec, arts, (a.controller,))[a.controller]
    law = dataclasses.replace(law, K=law.K * a.scale)
    if a.no_spring:
        if law.S is not None:
            raise SystemExit("--no-spring: this law is already translation-invariant (S is set)")
        law = dataclasses.replace(law, S=without_spring(law.n))
    config = dataclasses.replace(layered_config(spec), diagnostics=False)
    scenario = spec.scenario(m["scenario"])
    lines = a.out.with_suffix(".jsonl")
    lines.parent.mkdir(parents=True, exist_ok=True)
    done = {}
    if lines.exists():
        done = {r["seed"]: r for r in map(json.loads, lines.read_text().splitlines())}
    first, end = (int(x) for x in a.seeds.split(":"))
    with lines.open("a") as f:
        for seed in range(first, end):
            if seed in done:
                continue
            sc = trial_scenario(spec, scenario, seed, m["magnitude"])
            log = run_a1_trial(spec, sc, law, config=config)
            at = log.attrs
            done[seed] = {"seed": seed, "survived": bool(at["survived"]),
                          "failure_time_s": float(at["failure_time_s"]),
                          "failure_reason": at["failure_reason"]}  # fmt: skip
            f.write(json.dumps(done[seed]) + "\n")
            f.flush()
            print(f"seed {seed}: survived {at['survived']} {at['failure_reason']}", flush=True)
    seeds = sorted(s for s in done if first <= s < end)

    def write(tmp: Path) -> None:
        with h5py.File(tmp, "w") as h:
            g = h.create_group(a.label or a.controller)
            g["seeds"] = np.array(seeds)
            g["survived"] = np.array([done[s]["survived"] for s in seeds])
            g.attrs.update(scale=a.scale, no_spring=a.no_spring, source=str(a.folder))

    write_atomic(a.out, write)
    k = sum(done[s]["survived"] for s in seeds)
    print(f"{a.controller} x {a.scale:g}{' without its spring' if a.no_spring else ''}: "
          f"{k}/{len(seeds)} survived; wrote {a.out}")  # fmt: skip


if __name__ == "__main__":
    main()
