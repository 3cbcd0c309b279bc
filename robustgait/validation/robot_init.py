"""A complete starting spec for a new robot (``robustgait robot init``): :func:`robot_spec`.

The spec of a robot is the shipped A1 spec (``gaits/trot_0p5.toml``, or ``base``) with what the
robot is and what was scaled to the A1 by hand rewritten by stated rules:

* ``[model]``: where its MJCF lies and how to read it; ``[robot]``: the template derived from it
  (:class:`~robustgait.sim.robot.description.RobotDescription`);
* forces scale with the weight m g (the A1's 12.453 kg): ``mpc.f_max_N``, the scenarios'
  forces, the tune's force budgets and ``w_scale_N``, ``synth.w_scale_N``, the robust term's
  ``v_max_N`` and the observer's limit, the RL terrain force; the payload scales with m;
* the MPC's force weight ``mpc.R_diag`` scales with 1 / m², so that a state error costs what
  it costs on the A1 against the same acceleration's forces (the forces grow with m; without
  this the A1's Q gives no orbit on a 40 kg a2 or heavier: the trunk tilts away);
* lengths scale with the leg (thigh + calf; the A1's 0.40 m): the failure reach (= the leg),
  the tune's reach budget, the block heights; the COM band is [0.48 z0, z0 + 0.15];
* the swing apex is 0.3 × the hip height (Quadruped-PyMPC's rule);
* the tune's plant friction is the foot-floor friction MuJoCo applies.

Everything else (the gait, the MPC weights' starting point, the synthesis) is the A1's and is
re-tuned by ``tune``. :func:`robot_spec` also returns, for the A1 itself, the values where the
rules differ from what the A1 spec states, so the header can say which and why.
"""

from __future__ import annotations

import copy
import math
from pathlib import Path

from robustgait.sim.robot.canonical import RobotSource
from robustgait.sim.robot.description import DEFAULT_JOINT_PATTERN, RobotDescription

__all__ = ["A1_LEG_M", "A1_MASS_KG", "robot_spec", "toml_text"]

A1_MASS_KG = 12.453
A1_LEG_M = 0.40
A1_HIP_HEIGHT_M = 0.2686

FORCE_FIELDS = (
    ("mpc", "f_max_N"),
    ("tune", "budget_force_xy_N"),
    ("tune", "budget_force_z_N"),
    ("tune", "w_scale_N"),
    ("synth", "w_scale_N"),
    ("validate", "v_max_N"),
    ("validate", "observer_max_N"),
    ("rmpc", "random_force_N"),
)
LENGTH_FIELDS = (("tune", "budget_reach_m"), ("rmpc", "block_height_m"))
SCENARIO_FORCES = ("peak_N", "max_N")


def _scale(value, s: float, digits: int):
    if isinstance(value, list):
        return [_scale(v, s, digits) for v in value]
    return round(float(value) * s, digits)


def robot_spec(
    desc: RobotDescription, source: RobotSource, base: dict, name: str
) -> tuple[dict, list[str]]:
    """(the spec as a TOML dict, one line per rule applied) for the robot ``desc`` (module
    text); ``base`` is the A1 spec it starts from, as ``tomllib`` reads it."""
    spec = copy.deepcopy(base)
    spec["name"] = name
    model: dict = {"file": source.file}
    if source.package:
        model["package"] = source.package
    if source.joint_pattern != DEFAULT_JOINT_PATTERN:
        model["joint_pattern"] = source.joint_pattern
    if source.keyframe:
        model["keyframe"] = source.keyframe
    if source.standing_pose_rad is not None:
        model["standing_pose_rad"] = list(source.standing_pose_rad)
    if source.timestep_s is not None:
        model["timestep_s"] = source.timestep_s
    if source.add_floor:
        model["add_floor"] = True
    spec = {"name": name, "model": model, "robot": desc.robot_table(),
            **{k: v for k, v in spec.items() if k not in ("name", "model", "robot")}}  # fmt: skip
    s_f = desc.mass_kg / A1_MASS_KG
    s_l = desc.reach_m / A1_LEG_M
    z0 = desc.com_height_m
    notes = [f"forces x {s_f:.3f} (m / {A1_MASS_KG} kg), mpc.R_diag x {1 / s_f**2:.4f} (1 / that"
             f"^2), lengths x {s_l:.3f} (leg / 0.40 m)"]  # fmt: skip
    for section, field in FORCE_FIELDS:
        if field in spec.get(section, {}):
            spec[section][field] = _scale(spec[section][field], s_f, 1)
    if "R_diag" in spec.get("mpc", {}):
        spec["mpc"]["R_diag"] = [round(float(r) / (s_f * s_f), 6) for r in spec["mpc"]["R_diag"]]
    for section, field in LENGTH_FIELDS:
        if field in spec.get(section, {}):
            spec[section][field] = _scale(spec[section][field], s_l, 4)
    for sc in spec.get("scenarios", {}).values():
        for field in SCENARIO_FORCES:
            if field in sc:
                sc[field] = _scale(sc[field], s_f, 1)
        if "payload_kg" in sc:
            sc["payload_kg"] = _scale(sc["payload_kg"], s_f, 2)
        if "terrain_block_height_m" in sc:
            sc["terrain_block_height_m"] = _scale(sc["terrain_block_height_m"], s_l, 4)
    spec.setdefault("failure", {}).update(
        com_height_min_m=round(0.48 * z0, 3), com_height_max_m=round(z0 + 0.15, 3),
        max_leg_reach_m=round(desc.reach_m, 3),
    )  # fmt: skip
    spec.setdefault("wbc", {})["swing_apex_m"] = round(0.3 * desc.hip_height_m, 3)
    spec.setdefault("tune", {})["plant_friction_mu"] = round(desc.friction_mu, 3)
    notes.append(
        f"failure band [{0.48 * z0:.3f}, {z0 + 0.15:.3f}] m = [0.48 z0, z0 + 0.15], reach "
        f"{desc.reach_m:.3f} m = thigh + calf; swing apex {0.3 * desc.hip_height_m:.3f} m = 0.3 "
        f"x hip height; plant friction {desc.friction_mu:g} (MuJoCo's foot-floor mixing)"
    )
    return spec, notes


def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, float):
        if not math.isfinite(v):
            raise ValueError(f"TOML has no {v}")
        return repr(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    raise TypeError(f"no TOML form for {type(v).__name__}")


def toml_text(spec: dict, header: list[str]) -> str:
    """``spec`` (tables of scalars and lists, one level of sub-tables) as TOML, the
    ``header`` lines as comments first."""
    lines = [f"# {h}" for h in header]
    top = {k: v for k, v in spec.items() if not isinstance(v, dict)}
    lines += [f"{k} = {_value(v)}" for k, v in top.items()]

    def table(path: str, body: dict) -> None:
        scalars = {k: v for k, v in body.items() if not isinstance(v, dict)}
        lines.extend(["", f"[{path}]"] + [f"{k} = {_value(v)}" for k, v in scalars.items()])
        for k, v in body.items():
            if isinstance(v, dict):
                table(f"{path}.{k}", v)

    for k, v in spec.items():
        if isinstance(v, dict):
            table(k, v)
    return "\n".join(lines) + "\n"


def default_base() -> Path:
    """The shipped A1 spec the rules start from (the repository's ``gaits/trot_0p5.toml``)."""
    return Path(__file__).resolve().parents[2] / "gaits" / "trot_0p5.toml"


def description_lines(desc: RobotDescription, source: RobotSource) -> list[str]:
    """What ``robot describe`` prints: the description, then the checks it passed."""

    def f3(rows) -> str:
        return "[" + ", ".join("[" + ", ".join(f"{v:.5f}" for v in r) + "]" for r in rows) + "]"

    lines = [
        f"model            {source.label}",
        f"trunk            {desc.trunk_name} (the free joint's body)",
        f"mass             {desc.mass_kg:.3f} kg",
        f"COM height       {desc.com_height_m:.4f} m (standing pose lowered onto the floor)",
        f"inertia (COM)    {f3(desc.inertia_kgm2.tolist())} kg m^2, trunk axes",
        f"leg              thigh {desc.legs[0].thigh_m:.3f} m + calf {desc.legs[0].calf_m:.3f} m",
        f"hip height       {desc.hip_height_m:.3f} m",
        f"friction         {desc.friction_mu:g} (foot on floor, MuJoCo's mixing)",
        f"timestep         {desc.timestep_s * 1e3:g} ms",
    ]
    for leg in desc.legs:
        x, y = desc.foot_offsets_m["FR FL RR RL".split().index(leg.name)]
        lines.append(
            f"leg {leg.name}           dofs {leg.dofs[0]}-{leg.dofs[2]}, torque limits "
            f"{'/'.join(f'{t:g}' for t in leg.torque_limit_Nm)} N m, foot r "
            f"{leg.foot_radius_m:.4f} m at ({x:+.3f}, {y:+.3f}), {len(leg.shank_geoms)} shank geoms"
        )
    lines.append(
        "checks passed    one free joint; 12 hinge joints; one torque motor each, finite limits; "
        "sphere feet; a floor under every foot; each foot on its corner; step <= 1 ms"
    )
    return lines
