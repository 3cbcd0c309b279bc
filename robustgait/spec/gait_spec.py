"""The whole gait spec: every section, its cross-checks and derived quantities."""

from __future__ import annotations

from pydantic import Field, model_validator

from robustgait.spec.base import SpecError, _Frozen
from robustgait.spec.loop import WBC, A1Loop, Failure, Validate
from robustgait.spec.model import Model
from robustgait.spec.rmpc import RMPC
from robustgait.spec.scenario import Scenario
from robustgait.spec.synthesis import MPC, Floquet, Gait, Linearize, Orbit, Plant, Robot, Synth
from robustgait.spec.tune import Tune


class GaitSpec(_Frozen):
    """A whole gait spec: what every stage reads."""

    LATER_FIELDS = ("model",)

    name: str = Field(..., pattern=r"^[A-Za-z0-9_.-]+$", description="artifact folder name")
    model: Model = Model()
    robot: Robot = Robot()
    gait: Gait = Gait()
    mpc: MPC = MPC()
    plant: Plant = Plant()
    orbit: Orbit = Orbit()
    tune: Tune = Tune()
    linearize: Linearize = Linearize()
    floquet: Floquet = Floquet()
    synth: Synth = Synth()
    scenarios: dict[str, Scenario] = Field(default_factory=dict)
    failure: Failure = Failure()
    validate_: Validate = Field(Validate(), alias="validate")
    wbc: WBC = WBC()
    a1: A1Loop = A1Loop()
    rmpc: RMPC = RMPC()

    @model_validator(mode="after")
    def _cross_checks(self) -> GaitSpec:
        M = self.gait.period_samples
        if self.floquet.vertices != "all":
            bad = [k for k in self.floquet.vertices if not 0 <= k < M]
            if bad:
                raise ValueError(
                    f"floquet.vertices {bad} outside 0..{M - 1} (gait.period_samples = {M})"
                )
            if not self.floquet.vertices:
                raise ValueError("floquet.vertices must name at least one sample")
        if not self.model.builtin and "robot" not in self.model_fields_set:
            raise ValueError(
                f"[model] names {self.model.file}: its [robot] table is required (the template "
                "of that robot); write it with `robustgait robot init MODEL SPEC.toml`"
            )
        if self.mpc.horizon >= M // 2:
            raise ValueError(f"mpc.horizon must be shorter than one step ({M // 2} samples)")
        return self

    # --- derived quantities -------------------------------------------------------------
    @property
    def validation(self) -> Validate:
        return self.validate_

    def scenario(self, name: str) -> Scenario:
        if name not in self.scenarios:
            known = ", ".join(sorted(self.scenarios)) or "none defined"
            raise SpecError(
                f"unknown scenario '{name}' (spec has: {known}); add a [scenarios.{name}] table"
            )
        return self.scenarios[name]

    def vertex_indices(self) -> list[int]:
        M = self.gait.period_samples
        return list(range(M)) if self.floquet.vertices == "all" else list(self.floquet.vertices)
