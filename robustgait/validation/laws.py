"""The three controllers of a validation, from the synthesis artifacts (eq. 22)."""

from __future__ import annotations

from pathlib import Path

from robustgait.artifacts import Artifact, read_artifact
from robustgait.control.robust_law import RobustLaw
from robustgait.spec import GaitSpec

CONTROLLERS = ("normal", "h2", "hinf")


def upstream_paths(out_dir: Path, controllers: tuple[str, ...]) -> dict[str, Path]:
    stages = ["gait"] if controllers == ("normal",) else ["gait", "floquet", "synth"]
    return {s: Path(out_dir) / f"{s}.h5" for s in stages}


def load_laws(
    spec: GaitSpec, out_dir: Path, controllers: tuple[str, ...], spec_arg: str = "SPEC"
) -> tuple[dict[str, RobustLaw], dict[str, Artifact]]:
    """RobustLaw per controller (K = 0 for 'normal'), and the artifacts they came from."""
    arts = {
        s: read_artifact(p, s, spec, spec_arg)
        for s, p in upstream_paths(out_dir, controllers).items()
    }
    gait = arts["gait"]
    Z, contact = gait["z_aug"], gait["contact"]
    laws: dict[str, RobustLaw] = {}
    for c in controllers:
        if c == "normal":
            laws[c] = RobustLaw.zero(Z, contact)
            continue
        fl, syn = arts["floquet"], arts["synth"]
        n = fl["Lambda_inv"].shape[2]
        laws[c] = RobustLaw(
            K=syn.group(c).data["K"],
            Lambda_inv=fl["Lambda_inv"],
            Z_star=Z[:, :n],
            contact=contact,
            position_feedback=spec.validation.position_feedback,
            name=c,
            v_max_N=spec.validation.v_max_N,
        )
    return laws, arts
