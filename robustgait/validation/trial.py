"""One validation trial's log and outcome, the same record for both plants."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from robustgait.artifacts import Group
from robustgait.errors import UserError
from robustgait.spec import GaitSpec


@dataclass
class TrialLog:
    """Time series (datasets) and outcome attributes of one controller's run.

    Required attributes: ``survived`` (bool), ``failure_time_s`` (nan when survived),
    ``failure_reason`` ('' when survived). Plants add their own series and figures.
    """

    controller: str
    data: dict[str, np.ndarray] = field(default_factory=dict)
    units: dict[str, str] = field(default_factory=dict)
    attrs: dict[str, Any] = field(default_factory=dict)

    @property
    def survived(self) -> bool:
        return bool(self.attrs["survived"])

    def to_group(self) -> Group:
        return Group(data=dict(self.data), attrs=dict(self.attrs), units=dict(self.units))


def tilt_reason(tilt_rad: float, limit_rad: float) -> str:
    """The failure reason of a roll or pitch beyond ``failure.max_tilt_rad``, e.g. "tilt 35°
    exceeded the 34° limit" (one decimal where whole degrees would read equal)."""
    a, b = math.degrees(tilt_rad), math.degrees(limit_rad)
    digits = 0 if round(a) != round(b) else 1
    return f"tilt {a:.{digits}f}° exceeded the {b:.{digits}f}° limit"


@dataclass(frozen=True)
class Outcome:
    """Why and when a trial ended early (or that it did not)."""

    survived: bool
    failure_time_s: float = float("nan")
    failure_reason: str = ""

    def attrs(self) -> dict[str, Any]:
        return {
            "survived": self.survived,
            "failure_time_s": self.failure_time_s,
            "failure_reason": self.failure_reason,
        }


#: Where each value of ``mpc.position_reference`` applies.
POSITION_REFERENCES: dict[str, tuple[str, ...]] = {
    "absolute": ("srb", "a1"),
    "reanchored": ("srb", "a1"),
    "touchdown": ("a1",),
}


class PositionReferenceError(UserError, ValueError):
    """``mpc.position_reference`` set to a mode the chosen plant does not have."""


def check_plant_reference(spec: GaitSpec, plant: str) -> None:
    """Refuse a ``mpc.position_reference`` that would do nothing on ``plant``."""
    mode = spec.mpc.position_reference
    if plant not in POSITION_REFERENCES[mode]:
        raise PositionReferenceError(
            f"mpc.position_reference = '{mode}' applies to the A1 layered loop only (the "
            f"template has no touchdown re-anchoring); use 'absolute' or 'reanchored' with "
            f"--plant {plant}"
        )
