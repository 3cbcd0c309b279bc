"""Reading a spec (TOML + ``--set`` overrides) and its canonical JSON and hashes."""

from __future__ import annotations

import hashlib
import json
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from robustgait.spec.base import SpecError
from robustgait.spec.gait_spec import GaitSpec

_UNION_BRANCHES = frozenset({"float", "int", "str", "bool", "list[float]"})
"""Tags pydantic puts in an error's location for the branch of a union (``W_v: float |
Vec12``): not part of the field's dotted name."""


def _format_error(err: ValidationError, source: str) -> str:
    errors = err.errors()
    # A non-finite number inside one branch of a union is the real problem, not the other
    # branch's type mismatch that pydantic lists first.
    e = next((x for x in errors if x["type"] == "finite_number"), errors[0])
    loc = ".".join(str(p) for p in e["loc"] if p not in _UNION_BRANCHES) or "spec"
    if e["type"] == "finite_number":
        return (
            f"{source}: field '{loc}' is {e['input']}; give a finite number (inf and nan are "
            "refused everywhere in the spec)"
        )
    if e["type"] == "extra_forbidden":
        return f"{source}: unknown field '{loc}'; remove it or check its spelling"
    if e["type"] == "missing":
        return f"{source}: missing field '{loc}'; add it"
    msg = e["msg"].removeprefix("Value error, ")
    return f"{source}: field '{loc}': {msg}"


def _parse_value(text: str) -> Any:
    """Parse the right-hand side of ``--set key=value`` as a TOML value (bare strings allowed)."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def apply_overrides(data: dict[str, Any], overrides: list[str]) -> dict[str, Any]:
    """Apply ``dotted.key=value`` overrides to a raw spec dictionary (copy)."""
    out = json.loads(json.dumps(data))
    for item in overrides:
        if "=" not in item:
            raise SpecError(f"--set '{item}': expected dotted.key=value, e.g. gait.speed_mps=0.3")
        key, value = item.split("=", 1)
        parts = key.strip().split(".")
        node = out
        for p in parts[:-1]:
            node = node.setdefault(p, {})
            if not isinstance(node, dict):
                raise SpecError(f"--set '{item}': '{p}' is not a table")
        node[parts[-1]] = _parse_value(value.strip())
    return out


def load_spec(path: str | Path, overrides: list[str] | None = None) -> GaitSpec:
    """Read a TOML gait spec, apply overrides and validate; raise :class:`SpecError`."""
    p = Path(path)
    if not p.is_file():
        raise SpecError(f"{p}: no such gait spec; pass a TOML file such as gaits/trot_0p5.toml")
    try:
        data = tomllib.loads(p.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise SpecError(f"{p}: not valid TOML ({exc}); fix the syntax") from None
    data = apply_overrides(data, overrides or [])
    try:
        return GaitSpec.model_validate(data)
    except ValidationError as err:
        raise SpecError(_format_error(err, str(p))) from None


# The spec sections each stage reads, itself and upstream: an artifact records the hash of
# these only, so changing e.g. synth.W_v makes synth.h5 stale but not gait.h5, and adding a
# scenario makes nothing stale.
_GAIT_SECTIONS = ("name", "robot", "gait", "mpc", "plant", "orbit")
STAGE_SECTIONS: dict[str, tuple[str, ...]] = {
    "tune": (*_GAIT_SECTIONS, "tune"),
    "gait": _GAIT_SECTIONS,
    "linearize": (*_GAIT_SECTIONS, "linearize"),
    "floquet": (*_GAIT_SECTIONS, "linearize", "floquet"),
    "synth": (*_GAIT_SECTIONS, "tune", "linearize", "floquet", "synth"),
    # the vertex network of the RL-based robust MPC: trained on the A1 loop
    "rmpc": (*_GAIT_SECTIONS, "model", "tune", "failure", "wbc", "a1", "rmpc"),
}


# Fields of a stage's sections that change no control, left out of its hash: the A1's per-tick
# diagnostics are logging only (tests/test_layered.py) and campaigns switch them off anyway.
OBSERVATION_ONLY: dict[str, tuple[str, ...]] = {"a1": ("diagnostics",)}


def without_fields(
    data: dict[str, Any], drop: Mapping[str, tuple[str, ...] | None]
) -> dict[str, Any]:
    """A spec dump without the fields of ``drop``: per section, the named fields, or the whole
    section for None (a copy; ``data`` is not changed)."""
    out = dict(data)
    for section, fields in drop.items():
        if fields is None:
            out.pop(section, None)
        elif isinstance(out.get(section), dict):
            out[section] = {k: v for k, v in out[section].items() if k not in fields}
    return out


def one_scenario(data: dict[str, Any], scenario: str) -> dict[str, Any]:
    """A spec dump with only ``scenario`` among its scenarios (what a run of it reads), a copy."""
    scenarios = data.get("scenarios", {})
    return {**data, "scenarios": {k: v for k, v in scenarios.items() if k == scenario}}


def stage_view(data: dict[str, Any], stage: str | None) -> dict[str, Any]:
    """What of a spec dump (``model_dump(mode="json")``) a stage's hash covers: the sections
    it depends on (:data:`STAGE_SECTIONS`; all for stages not listed, such as validate),
    without the :data:`OBSERVATION_ONLY` fields."""
    if stage not in STAGE_SECTIONS:
        return data
    out = {k: v for k, v in data.items() if k in STAGE_SECTIONS[stage]}
    return without_fields(out, OBSERVATION_ONLY)


def canonical_json(spec: GaitSpec, stage: str | None = None) -> str:
    """The resolved spec as canonical JSON: sorted keys, no whitespace; with ``stage``, only
    what that stage's hash covers (:func:`stage_view`)."""
    data = stage_view(spec.model_dump(mode="json", by_alias=True), stage)
    return json.dumps(data, sort_keys=True, separators=(",", ":"))


def spec_sha256(spec: GaitSpec, stage: str | None = None) -> str:
    return hashlib.sha256(canonical_json(spec, stage).encode()).hexdigest()


def first_names(names: list[str], limit: int = 4) -> str:
    """``names`` for a one-line message: the first ``limit``, then how many more."""
    more = f" and {len(names) - limit} more" if len(names) > limit else ""
    return ", ".join(names[:limit]) + more


def spec_differences(old: Any, new: Any, prefix: str = "") -> list[str]:
    """Dotted names of the fields whose values differ between two spec dumps (the dicts of
    ``json.loads(canonical_json(spec))``), e.g. ``['scenarios.push.peak_N', 'synth.W_v']``;
    a field present in one only counts as differing."""
    if isinstance(old, dict) and isinstance(new, dict):
        out: list[str] = []
        for k in sorted(set(old) | set(new)):
            name = f"{prefix}.{k}" if prefix else str(k)
            if k not in old or k not in new:
                out.append(name)
            else:
                out += spec_differences(old[k], new[k], name)
        return out
    return [] if old == new else [prefix or "spec"]
