"""What the failure reasons and the campaign summary say: the words a reader acts on."""

from __future__ import annotations

import json
import math

import mujoco

from robustgait.artifacts import Group
from robustgait.validation.report import TALLY_SHOWN, summary_lines
from robustgait.validation.runner import reason_category, reason_tally
from robustgait.validation.trial import tilt_reason


def test_a_tilt_failure_names_the_limit_it_exceeded() -> None:
    assert tilt_reason(math.radians(35.2), math.radians(34.0)) == "tilt 35° exceeded the 34° limit"
    # whole degrees would read "34° exceeded the 34° limit"
    near = tilt_reason(math.radians(34.3), math.radians(34.0))
    assert near == "tilt 34.3° exceeded the 34.0° limit"
    assert reason_category("tilt 35° exceeded the 34° limit") == "tilt #° exceeded the #° limit"


def test_a_tally_groups_reasons_without_showing_its_placeholders() -> None:
    reasons = ["tilt 35° exceeded the 34° limit", "tilt 52° exceeded the 34° limit",
               "trunk link touched the block_17", "trunk link touched the block_3", "",
               "foot RL 0.41 m from its hip (reach)", "tilt 34.4° exceeded the 34.4° limit",
               "foot RL 0.45 m from its hip (reach)"]  # fmt: skip
    tally = reason_tally(reasons)
    # the limit printed as 34° and as 34.4° is one limit; 0.41 and 0.45 m are a range
    assert tally == {"tilt 34.4-52° exceeded the 34° limit": 3, "trunk link touched the block": 2,
                     "foot RL 0.41-0.45 m from its hip (reach)": 2}  # fmt: skip
    assert not any("#" in k for k in tally)


def _root(tally: dict[str, int]) -> Group:
    g = Group(attrs={"trials": 10, "successes": 10 - sum(tally.values()), "success_rate": 0.5,
                     "ci_low": 0.2, "ci_high": 0.8, "failure_tally_json": json.dumps(tally),
                     "median_failure_time_s": 3.0, "median_failure_distance_m": 1.2})  # fmt: skip
    attrs = {"plant": "a1", "scenario": "random_force", "magnitude_field": "max_N",
             "magnitude": 55.0, "paper_magnitude": 55.0, "calibrated_magnitude": math.nan,
             "scenario_json": json.dumps({"kind": "none"}), "trials_done": 10,
             "trials_requested": 10, "controllers_json": json.dumps(["normal"])}  # fmt: skip
    return Group(attrs=attrs, groups={"normal": g})


def test_the_summary_calls_the_magnitude_the_specs_and_counts_unshown_reasons() -> None:
    tally = {"tilt 35-41° exceeded the 34° limit": 2, "trunk touched the ground": 1,
             "foot FR 0.41 m from its hip (reach)": 1, "COM height 0.1 m outside the band": 1,
             "simulation diverged (state not finite)": 1}  # fmt: skip
    lines = summary_lines(_root(tally))
    assert "#" not in "\n".join(lines)
    assert "(spec 55 N)" in lines[0] and "paper" not in lines[0]
    assert len(tally) > TALLY_SHOWN
    assert lines[-1].endswith("; 2 more reasons x2 (see failure_tally_json)"), lines[-1]
    few = summary_lines(_root({"trunk touched the ground": 1}))
    assert "more reasons" not in few[-1]


def test_an_unnamed_geom_is_named_by_its_link() -> None:
    from robustgait.validation.a1 import _geom_name

    model = mujoco.MjModel.from_xml_string(
        '<mujoco><worldbody><geom type="plane" size="1 1 1"/><body name="FR_calf">'
        '<freejoint/><geom type="sphere" size="0.1"/></body></worldbody></mujoco>'
    )
    assert _geom_name(model, 1) == "FR_calf link"
    assert _geom_name(model, 0) == "ground"
