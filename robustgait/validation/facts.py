"""Fact records: the committed evidence behind a number that is not a campaign's success rate
(a tuned design, a certified norm, a margin, a stage's wall time, a benchmark's figure), and
the tables and inline numbers rendered from them.

A fact record (``docs/results/records/<name>.json``, schema ``robustgait/facts``) is written
by ``robustgait record ARTIFACT [ARTIFACT ...] DEST`` from stage artifacts (tune, gait,
linearize, floquet, synth) and single validate runs, or by a benchmark (``bench/*.py
--record DEST``). It holds the command that makes them, their provenance (each file's sha256,
the spec hash, the commit, the dependency versions) and every scalar they hold, flat:

* ``<stage>.<attr>`` for a root attribute (``gait.constraint_margin``), where the stage is the
  artifact's schema (``tune``, ``gait``, ``linearize``, ``floquet``, ``synth``, ``validate``);
* ``<stage>.<group>.<attr>`` for a group's (``synth.h2.mu``, ``validate.normal.survived``),
  and ``<stage>.<group>.<dataset>`` for a short numeric dataset (``synth.h2.vertex_norm_sq``);
* ``spec.<section>.<field>`` for the resolved spec of the last artifact that holds one;
* ``stages.wall_time_s``, the stage artifacts' wall times summed
  (``spec.robot.mass_kg``).

A page renders facts in two forms, their paths relative to the page::

    <!-- facts: records/a.json records/b.json | robot={title} | H2 μ={synth.h2.mu:.3g} -->
    | ... one row per record, rendered ... |
    <!-- /facts -->

    the margin is <!-- fact: records/a.json {gait.constraint_margin:.1f} N -->19.7 N<!-- /fact -->

A template is text with ``{key}``, ``{key:format}`` or ``{key[i]:format}`` (a list's element)
fields; a list is rendered element by element, joined by " / "; ``{title}`` is the record's
title. ``robustgait render`` writes them
and ``render --check`` (and ``tests/test_results.py``) fails when one differs.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path
from typing import Any

import numpy as np

from robustgait.artifacts import Group, file_sha256, load
from robustgait.errors import UserError
from robustgait.validation.snapshot import text_of

__all__ = [
    "SCHEMA",
    "artifact_facts",
    "facts_record",
    "render_facts",
    "write_measured",
    "write_record",
]

SCHEMA = "robustgait/facts"
VERSION = 1
BLOCK = re.compile(
    r"(<!-- facts: (?P<files>[^|>]*?) \| (?P<cols>[^>]*?) -->\n)(?P<body>.*?)"
    r"(?P<end><!-- /facts -->)",
    re.S,
)
CELL = re.compile(
    r"(<!-- fact: (?P<file>\S+) (?P<tmpl>.*?) -->)(?P<body>.*?)(?P<end><!-- /fact -->)"
)
FIELD = re.compile(r"\{(?P<key>[^{}:\[]+)(?:\[(?P<index>\d+)\])?(?::(?P<fmt>[^{}]*))?\}")
MAX_LIST = 16  # longer datasets are arrays, not facts
MAX_TEXT = 200  # longer strings (definitions, JSON) are not facts
PROVENANCE_ATTRS = ("spec_sha256", "git_commit", "created_utc", "robustgait_version")


class FactsError(UserError, ValueError):
    """A fact record that cannot be written, read or rendered (the message names why)."""


def _scalar(v: Any) -> Any:
    """A JSON value for an attribute or a short dataset, or ``None`` for what is not a fact."""
    if isinstance(v, bytes | np.bytes_):
        v = v.decode()
    if isinstance(v, str):
        return v if len(v) <= MAX_TEXT else None
    a = np.asarray(v)
    if a.dtype.kind not in "biuf" or a.ndim > 1 or a.size > MAX_LIST:
        return None
    if a.ndim == 1:
        return [_number(x) for x in a.tolist()]
    return _number(a.item())


def _number(x: Any) -> Any:
    if isinstance(x, float) and not math.isfinite(x):
        return None  # JSON holds no NaN: a missing value (a failure time of a survivor)
    return x


def _flat(prefix: str, g: Group, out: dict[str, Any], depth: int = 0) -> None:
    for k, v in g.attrs.items():
        if k.endswith("_json") or k == "spec_json":
            continue
        s = _scalar(v)
        if s is not None:
            out[f"{prefix}.{k}"] = s
    for k, v in g.data.items():
        s = _scalar(v) if np.asarray(v).dtype.kind in "biuf" else None
        if s is not None:
            out[f"{prefix}.{k}"] = s
    if depth == 0:
        for k, sub in g.groups.items():
            if k != "inputs":
                _flat(f"{prefix}.{k}", sub, out, depth + 1)


def _spec_facts(obj: Any, prefix: str, out: dict[str, Any]) -> None:
    if isinstance(obj, dict):
        for k, v in obj.items():
            _spec_facts(v, f"{prefix}.{k}", out)
    elif isinstance(obj, list) and len(obj) <= MAX_LIST and all(
        isinstance(x, int | float) for x in obj
    ):
        out[prefix] = obj
    elif isinstance(obj, int | float | bool | str) and not isinstance(obj, list):
        if not isinstance(obj, str) or len(obj) <= MAX_TEXT:
            out[prefix] = obj


def artifact_facts(path: Path) -> tuple[str, dict[str, Any], dict[str, Any]]:
    """(stage, facts, provenance) of one artifact: its stage's scalars, flat."""
    root = load(path).root
    schema = str(_scalar(root.attrs.get("schema", "")) or "")
    if not schema.startswith("robustgait/"):
        raise FactsError(f"{path}: not a robustgait artifact (no schema attribute)")
    stage = schema.split("/", 1)[1]
    if stage == "validate" and str(_scalar(root.attrs.get("mode", ""))) == "trials":
        raise FactsError(f"{path}: a campaign artifact; record it alone (its outcomes per seed)")
    facts: dict[str, Any] = {}
    _flat(stage, root, facts)
    prov = {k: _scalar(root.attrs[k]) for k in PROVENANCE_ATTRS if k in root.attrs}
    prov["sha256"] = file_sha256(Path(path))
    prov["path"] = str(path)
    return stage, facts, prov


def facts_record(
    artifacts: list[Path], title: str, command: str | None
) -> dict[str, Any]:
    """The fact record of ``artifacts`` (module text); ``command`` makes them again (a single
    run's artifact names its own)."""
    facts: dict[str, Any] = {}
    provenance: dict[str, Any] = {}
    spec = None  # the resolved spec of the last artifact that has one: the most downstream
    for path in artifacts:
        stage, f, prov = artifact_facts(path)
        if stage in provenance:
            raise FactsError(f"{path}: a second {stage} artifact; one of each stage per record")
        facts.update(f)
        provenance[stage] = prov
        root = load(path).root
        if "spec_json" in root.attrs:
            spec = json.loads(text_of(root.attrs["spec_json"]))
        if not command and "inputs" in root.groups:
            command = text_of(root.groups["inputs"].attrs.get("command", ""))
    stages = [k for k in provenance if k != "validate" and f"{k}.wall_time_s" in facts]
    if stages:  # the stages' time together (a single run's is its own)
        facts["stages.wall_time_s"] = sum(facts[f"{k}.wall_time_s"] for k in stages)
    if spec is not None:
        _spec_facts(spec, "spec", facts)
    if not command:
        raise FactsError("the artifacts do not say which command made them; pass --command")
    return {"schema": SCHEMA, "version": VERSION, "title": title, "command": command,
            "provenance": provenance, "facts": dict(sorted(facts.items()))}  # fmt: skip


def write_measured(dest: Path, title: str, facts: dict[str, Any]) -> Path:
    """Write a fact record of measured ``facts`` (a benchmark's figures): the command is this
    process's, the provenance today's environment (commit, versions, BLAS kernel, machine)."""
    import shlex
    import sys

    from robustgait.validation.snapshot import environment

    argv = [Path(sys.argv[0]).as_posix(), *sys.argv[1:]]
    rec = {"schema": SCHEMA, "version": VERSION, "title": title,
           "command": "python " + shlex.join(argv), "provenance": {"environment": environment()},
           "facts": {k: _number(v) for k, v in sorted(facts.items())}}  # fmt: skip
    return write_record(rec, dest)


def write_record(record: dict[str, Any], path: Path) -> Path:
    """Write a record (a fact or a result record) atomically as sorted, indented JSON."""
    from robustgait.files import write_text_atomic

    return write_text_atomic(Path(path), json.dumps(record, indent=1, sort_keys=True) + "\n")


def read_facts(path: Path) -> dict[str, Any]:
    """A fact record, checked for its schema."""
    try:
        rec = json.loads(Path(path).read_text())
    except (OSError, ValueError) as exc:
        raise FactsError(f"{path}: not a readable fact record ({type(exc).__name__})") from None
    if not isinstance(rec, dict) or rec.get("schema") != SCHEMA:
        raise FactsError(f"{path}: not a fact record (schema {SCHEMA})")
    return rec


def _value(v: Any, fmt: str) -> str:
    if isinstance(v, list):
        return " / ".join(_value(x, fmt) for x in v)
    if v is None:
        return "—"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, str):
        return v
    return format(v, fmt or "g")


def fill(template: str, rec: dict[str, Any], name: str) -> str:
    """``template`` with each ``{key:format}`` replaced by the record's fact."""

    def one(m: re.Match) -> str:
        key = m.group("key").strip()
        if key == "title":
            return rec["title"]
        if key not in rec["facts"]:
            raise FactsError(f"{name} has no fact '{key}'")
        v = rec["facts"][key]
        if m.group("index") is not None:
            i = int(m.group("index"))
            if not isinstance(v, list) or i >= len(v):
                raise FactsError(f"{name}: '{key}' has no element {i}")
            v = v[i]
        try:
            return _value(v, m.group("fmt") or "")
        except (ValueError, TypeError):
            raise FactsError(f"{name}: '{key}' cannot be formatted as '{m.group('fmt')}'") from None

    return FIELD.sub(one, template)


def _table(files: list[str], cols: list[str], folder: Path) -> str:
    heads, templates = [], []
    for c in cols:
        head, sep, tmpl = c.partition("=")
        if not sep:
            raise FactsError(f"a facts column '{c}' is not 'heading=template'")
        heads.append(head.strip())
        templates.append(tmpl.strip())
    lines = ["| " + " | ".join(heads) + " |", "|" + " --- |" * len(heads)]
    for f in files:
        rec = read_facts(folder / f)
        lines.append("| " + " | ".join(fill(t, rec, f) for t in templates) + " |")
    return "\n".join(lines) + "\n"


def render_facts(text: str, folder: Path) -> str:
    """``text`` with every facts block and fact cell rendered from its records."""

    def block(m: re.Match) -> str:
        files = m.group("files").split()
        if not files:
            raise FactsError("a facts block names no record")
        return m.group(1) + _table(files, m.group("cols").split(" | "), folder) + m.group("end")

    def cell(m: re.Match) -> str:
        rec = read_facts(folder / m.group("file"))
        return m.group(1) + fill(m.group("tmpl"), rec, m.group("file")) + m.group("end")

    return CELL.sub(cell, BLOCK.sub(block, text))
