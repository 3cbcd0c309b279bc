"""Disturbance scenarios of ``robustgait validate`` and the fields each kind reads."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from robustgait.spec.base import _Frozen


class Scenario(_Frozen):
    """A disturbance scenario for ``robustgait validate`` (a named table ``[scenarios.NAME]``).

    ``none``: no disturbance. ``push``: a half-sine force on the COM along ``axis`` with peak
    ``peak_N`` from ``start_s`` to ``end_s``. ``random_force``: a seeded, smooth random force in
    the horizontal plane with magnitude at most ``max_N`` and correlation time
    ``correlation_time_s``. The full-order plant also honours ``terrain`` and ``payload_kg``.
    """

    kind: Literal["none", "push", "random_force"]
    duration_s: float = Field(10.0, gt=0, le=600, description="simulated time (s)")
    axis: Literal["x", "y"] = Field("y", description="push direction (world axes)")
    peak_N: float = Field(0.0, ge=0, description="peak of the half-sine push (N)")
    start_s: float = Field(5.0, ge=0, description="push start (s)")
    end_s: float = Field(7.0, gt=0, description="push end (s)")
    max_N: float = Field(0.0, ge=0, description="largest random-force magnitude (N)")
    correlation_time_s: float = Field(0.5, gt=0, description="random-force correlation time (s)")
    seed: int = Field(0, ge=0, description="seed of the random force and of the terrain")
    payload_kg: float = Field(0.0, ge=0, description="payload fixed to the trunk (kg), A1 only")
    terrain: bool = Field(False, description="rough terrain of random blocks, A1 only")
    terrain_block_height_m: float = Field(0.05, gt=0, description="block height (m)")
    terrain_length_m: float = Field(30.0, gt=0, description="terrain length (m)")
    force_start_s: float | None = Field(
        None,
        ge=0,
        description="no disturbance force acts before this time (s); default (unset): when "
        "every controller is fully on, a1.law_start_s + a1.law_ramp_s on the A1 and 0 on the "
        "template (its robust law is on from t = 0); docs/design.md § Traps",
    )

    @model_validator(mode="after")
    def _consistent(self) -> Scenario:
        for name in sorted(self.model_fields_set):
            kinds = _KIND_FIELDS.get(name)
            # a dumped spec repeats every default: only a value that would act is refused
            changed = getattr(self, name) != type(self).model_fields[name].default
            if kinds is not None and self.kind not in kinds and changed:
                hint = _RIGHT_FIELD.get((self.kind, name), "remove it")
                raise ValueError(f"'{name}' does not apply to a {self.kind} scenario; {hint}")
            if name in _TERRAIN_FIELDS and not self.terrain and changed:
                raise ValueError(
                    f"'{name}' shapes the block terrain, which this scenario does not have; set "
                    "terrain = true or remove it"
                )
        if self.kind == "push":
            if self.end_s <= self.start_s:
                raise ValueError(f"push starts at {self.start_s} s but ends at {self.end_s} s")
            if self.end_s > self.duration_s:
                raise ValueError(
                    f"push ends at {self.end_s} s after the run ends ({self.duration_s} s)"
                )
        if self.kind == "random_force" and self.max_N <= 0:
            raise ValueError("random_force needs max_N > 0")
        return self


# Fields that only some scenario kinds read (all others apply to every kind); a value other
# than the default on another kind would be silently ignored, so the spec refuses it.
_KIND_FIELDS: dict[str, tuple[str, ...]] = {
    "axis": ("push",),
    "peak_N": ("push",),
    "start_s": ("push",),
    "end_s": ("push",),
    "max_N": ("random_force",),
    "correlation_time_s": ("random_force",),
}
# Fields that only a terrain scenario (terrain = true) reads, whatever its kind.
_TERRAIN_FIELDS = ("terrain_block_height_m", "terrain_length_m")
_RIGHT_FIELD: dict[tuple[str, str], str] = {
    ("random_force", "peak_N"): "the random force's magnitude is max_N",
    ("push", "max_N"): "the push's magnitude is peak_N",
    ("random_force", "start_s"): "the force's start time is force_start_s",
    ("none", "start_s"): "the force's start time is force_start_s",
}
