"""Gait specifications: validated, frozen pydantic models read from TOML.

A spec holds every parameter of ``docs/design.md`` § Spec with the paper's value as default.
The physical parameters of the A1 (mass, composite inertia, nominal foot positions, COM
height) are written into the spec files under ``gaits/``.

The resolved spec (file + ``--set`` overrides) is what gets hashed into every artifact
(:func:`canonical_json`, :func:`spec_sha256`).
"""

from robustgait.spec.base import LEG_NAMES, SpecError, Vec3, Vec12
from robustgait.spec.gait_spec import GaitSpec
from robustgait.spec.load import (
    STAGE_SECTIONS,
    apply_overrides,
    canonical_json,
    first_names,
    load_spec,
    one_scenario,
    spec_differences,
    spec_sha256,
    stage_view,
    without_fields,
)
from robustgait.spec.loop import WBC, A1Loop, Failure, Validate
from robustgait.spec.scenario import Scenario
from robustgait.spec.synthesis import MPC, Floquet, Gait, Linearize, Orbit, Plant, Robot, Synth
from robustgait.spec.tune import Tune

__all__ = [
    "LEG_NAMES", "MPC", "STAGE_SECTIONS", "WBC", "A1Loop", "Failure", "Floquet",
    "Gait", "GaitSpec", "Linearize", "Orbit", "Plant", "Robot", "Scenario", "SpecError", "Synth",
    "Tune", "Validate", "Vec3", "Vec12", "apply_overrides", "canonical_json", "first_names",
    "load_spec", "one_scenario", "spec_differences", "spec_sha256", "stage_view",
    "without_fields",
]
