"""Result records: the small, committed evidence behind every number the docs report, and the
tables rendered from them.

A record (``docs/results/records/<name>.json``) is written from a campaign artifact by
``robustgait record``. It holds the command that ran the campaign, the provenance of its
inputs (hashes, not arrays: the spec, the commit, the dependency versions, the BLAS kernel,
the model, each law's digest), every per-seed outcome, and the summary: k/n, the Wilson 95 %
interval and, against a baseline (a controller of the same campaign, or of another record on
the same seeds), the paired counts and the exact McNemar p. :func:`read_record` recomputes the
summary from the outcomes, so a record whose numbers were edited by hand does not read.

A page (``README.md``, ``docs/results/*.md``) names records in a block::

    <!-- results: records/go2_fig6_paper.json records/go2_fig6_tuned.json -->
    | ... the table, rendered ... |
    <!-- /results -->

A number in prose or in another table is a cell, ``<!-- cell: records/NAME.json CONTROLLER
-->k/n = rate % [lo, hi], p = ...<!-- /cell -->``; ``<!-- cell: FILE wall -->`` is the
campaign's wall time, from its trials' (``wall``: seconds per controller, and the workers), and
``<!-- cell: FILE magnitude -->`` its force or block height.
``robustgait render`` rewrites each block's
table and each cell from its records (paths relative to the page); ``render --check`` (and a
test) fails when a page's table or cell differs from its records.

A figure is ``<!-- figure: records/a.json records/b.json -> ../figures/NAME.png -->``: the
records' success rates with their intervals (:func:`robustgait.plots.results.records_figure`),
drawn by ``render`` and found stale by ``render --check`` through the digest of the records'
summaries that the PNG carries.
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path
from typing import Any

from robustgait.artifacts import Group, load
from robustgait.errors import UserError
from robustgait.validation.facts import render_facts, write_record
from robustgait.validation.snapshot import read_inputs, read_records, text_of
from robustgait.validation.stats import paired_counts, success

__all__ = [
    "RecordError",
    "read_record",
    "render_page",
    "is_campaign",
    "result_record",
    "seed_list",
    "seed_text",
    "render_figures",
    "stale_figures",
    "stale_pages",
    "write_record",
]

SCHEMA = "robustgait/result"
VERSION = 1
BLOCK = re.compile(r"(<!-- results: (?P<files>[^>]*?) -->\n)(?P<body>.*?)(<!-- /results -->)", re.S)
CELL = re.compile(
    r"(<!-- cell: (?P<file>\S+) (?P<controller>\S+) -->)(?P<body>.*?)(<!-- /cell -->)"
)


class RecordError(UserError, ValueError):
    """A result record that cannot be written, read or rendered (the message names why)."""


def _wall(root: Group, controllers: list[str]) -> dict[str, Any]:
    """The campaign's time: each controller's trials' wall seconds summed, and the workers
    (empty for an artifact older than its stored records)."""
    if "records_json" not in root.data:
        return {}
    recs = read_records(root.data["records_json"]).values()
    per = {c: round(sum(r.wall_s for r in recs if r.controller == c), 1) for c in controllers}
    return {"trial_s": per, "workers": int(root.attrs.get("workers", 1))}


def _outcomes(root: Group, controllers: list[str]) -> dict[str, dict[int, bool]]:
    """Per controller, seed -> survived, from the artifact's stored records (or, for an
    artifact older than those, its per-controller arrays)."""
    if "records_json" in root.data:
        recs = read_records(root.data["records_json"])
        return {c: {s: r.survived for (cc, s), r in sorted(recs.items()) if cc == c}
                for c in controllers}  # fmt: skip
    out = {}
    for c in controllers:
        g = root.groups[c]
        out[c] = {int(s): bool(v) for s, v in zip(g.data["seeds"], g.data["survived"], strict=True)}
    return out


def _provenance(root: Group) -> dict[str, Any]:
    """Hashes of what the campaign's trials read (its ``inputs`` group where it has one)."""
    a = root.attrs
    prov: dict[str, Any] = {
        "spec_sha256": text_of(a.get("spec_sha256", "")),
        "commit": text_of(a.get("git_commit", "")),
        "dependency_versions": json.loads(text_of(a.get("dependency_versions_json", "{}"))),
        "model_file": text_of(a.get("model_path", "")),
        "model_sha256": text_of(a.get("model_sha256", "")),
        "created_utc": text_of(a.get("created_utc", "")),
        "replayable": "inputs" in root.groups,
    }
    if "inputs" in root.groups:
        i = read_inputs(root.groups["inputs"])
        prov["laws"] = {c: law.digest() for c, law in i.plan.laws.items()}
        prov["blas_kernel"] = i.environment.get("blas_kernel", "")
        prov["commit"] = i.environment.get("commit", prov["commit"])
    return prov


def _summary(
    outcomes: dict[str, dict[int, bool]], baseline: tuple[str, dict[int, bool]] | None
) -> dict[str, Any]:
    """k/n, Wilson 95 % and, against ``baseline`` (name, seed -> survived), the paired
    counts and the exact McNemar p, per controller."""
    out = {}
    for c, by_seed in outcomes.items():
        s = success(by_seed[k] for k in sorted(by_seed))
        row: dict[str, Any] = {"k": s.k, "n": s.n, "rate": s.rate, "ci_low": s.ci_low,
                               "ci_high": s.ci_high}  # fmt: skip
        if baseline is not None and baseline[0] != c:
            p = paired_counts(c, by_seed, baseline[1])
            row["vs"] = {"baseline": baseline[0], "only_this": p.only_robust,
                         "only_baseline": p.only_normal, "both": p.both, "neither": p.neither,
                         "pairs": p.pairs, "mcnemar_p": p.mcnemar_p}  # fmt: skip
        out[c] = row
    return out


def _baseline(spec: str | None, outcomes: dict[str, dict[int, bool]], here: Path):
    """(label, seed -> survived) of ``--baseline``: a controller of this campaign, or
    ``RECORD.json:controller`` of another record (relative to the new record's folder)."""
    if not spec:
        return None
    if ":" in spec:
        file, c = spec.rsplit(":", 1)
        other = read_record(here / file if not Path(file).is_absolute() else Path(file))
        if c not in other["outcomes"]:
            has = ", ".join(other["outcomes"])
            raise RecordError(f"{file} has no controller '{c}' (it has {has})")
        return f"{other['title']}: {c}", _by_seed(other["outcomes"][c])
    if spec not in outcomes:
        raise RecordError(f"the campaign has no controller '{spec}' (it has {', '.join(outcomes)})")
    return spec, outcomes[spec]


def _bools(s: str) -> list[bool]:
    return [ch == "1" for ch in s]


def seed_text(seeds: list[int]) -> str:
    """Sorted seeds as ranges: [0, 1, 2, 5, 7, 8] -> '0-2,5,7-8'."""
    out, start = [], None
    for i, s in enumerate(seeds):
        if start is None:
            start = s
        if i + 1 == len(seeds) or seeds[i + 1] != s + 1:
            out.append(f"{start}" if start == s else f"{start}-{s}")
            start = None
    return ",".join(out)


def seed_list(text: str) -> list[int]:
    """The seeds of :func:`seed_text`."""
    out: list[int] = []
    for part in filter(None, text.split(",")):
        a, _, b = part.partition("-")
        out += list(range(int(a), int(b or a) + 1))
    return out


def _column(o: dict[int, bool]) -> dict[str, str]:
    """A controller's outcomes as stored: its seeds (ranges) and '1'/'0' per seed, in order."""
    seeds = sorted(o)
    return {"seeds": seed_text(seeds), "survived": "".join("1" if o[s] else "0" for s in seeds)}


def _by_seed(col: dict[str, str]) -> dict[int, bool]:
    return dict(zip(seed_list(col["seeds"]), _bools(col["survived"]), strict=True))


def is_campaign(path: Path) -> bool:
    """Whether ``path`` is a campaign artifact (``validate/*-trials*.h5``)."""
    a = load(path).root.attrs
    return text_of(a.get("schema", "")) == "robustgait/validate" and text_of(
        a.get("mode", "")
    ) == "trials"


def result_record(
    artifact: Path,
    title: str,
    out: Path,
    baseline: str | None = None,
    controllers: list[str] | None = None,
    command: str | None = None,
) -> dict[str, Any]:
    """The record of a campaign artifact (module text). ``baseline``: a controller of the
    campaign or ``OTHER.json:controller``; ``command``: for an artifact older than its
    inputs, the command that ran it."""
    root = load(artifact).root
    if not is_campaign(artifact):
        raise RecordError(f"{artifact}: not a campaign artifact (validate/*-trials*.h5)")
    ran = json.loads(text_of(root.attrs["controllers_json"]))
    names = controllers or ran
    missing = [c for c in names if c not in ran]
    if missing:
        raise RecordError(f"{artifact} did not run {', '.join(missing)} (it ran {', '.join(ran)})")
    if "inputs" in root.groups:
        command = command or text_of(root.groups["inputs"].attrs["command"])
    if not command:
        raise RecordError(f"{artifact} does not say which command ran it; pass --command")
    every = _outcomes(root, ran)
    outcomes = {c: every[c] for c in names}
    base = _baseline(baseline, every, Path(out).parent)
    a = root.attrs
    return {
        "schema": SCHEMA,
        "version": VERSION,
        "title": title,
        "controllers": names,
        "command": command,
        "plant": text_of(a["plant"]),
        "scenario": text_of(a["scenario"]),
        "magnitude_field": text_of(a["magnitude_field"]),
        "magnitude": float(a["magnitude"]),
        "provenance": _provenance(root),
        "baseline": baseline or "",
        "baseline_outcomes": {}
        if base is None or baseline in outcomes
        else {"label": base[0], **_column(base[1])},
        "outcomes": {c: _column(o) for c, o in outcomes.items()},
        "summary": _summary(outcomes, base),
        "wall": _wall(root, names),
    }


def _record_baseline(rec: dict[str, Any], outcomes: dict[str, dict[int, bool]]):
    b = rec.get("baseline", "")
    if not b:
        return None
    if b in outcomes:
        return b, outcomes[b]
    return rec["baseline_outcomes"]["label"], _by_seed(rec["baseline_outcomes"])


def read_record(path: Path) -> dict[str, Any]:
    """A record, checked: its schema, and its summary recomputed from its outcomes."""
    path = Path(path)
    try:
        rec = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise RecordError(f"{path}: not a readable result record ({type(exc).__name__})") from None
    if not isinstance(rec, dict) or rec.get("schema") != SCHEMA:
        raise RecordError(f"{path}: not a result record (schema {SCHEMA})")
    outcomes = {c: _by_seed(o) for c, o in rec["outcomes"].items()}
    again = _summary(outcomes, _record_baseline(rec, outcomes))
    if json.loads(json.dumps(again)) != rec["summary"]:
        raise RecordError(
            f"{path}: its summary is not what its per-seed outcomes give; write it again with "
            "`robustgait record`"
        )
    return rec


def _p(p: float) -> str:
    return "1" if p >= 0.9995 else (f"{p:.2g}" if p < 0.01 else f"{p:.2f}")


def _row(rec: dict[str, Any], c: str) -> str:
    s = rec["summary"][c]
    cell = f"{s['k']}/{s['n']} = {s['rate']:.3f} [{s['ci_low']:.3f}, {s['ci_high']:.3f}]"
    vs = s.get("vs")
    paired = "—"
    if vs is not None:
        on = f", {vs['pairs']} paired" if vs["pairs"] != s["n"] else ""
        paired = (f"{vs['only_this']} / {vs['only_baseline']}, p = {_p(vs['mcnemar_p'])} "
                  f"(vs {vs['baseline']}{on})")  # fmt: skip
    return f"| {rec['title']}{_mark(rec)} | {magnitude_text(rec)} | {c} | {cell} | {paired} |"


#: marks a result whose artifact predates the inputs it keeps (``provenance.replayable``)
NOT_REPLAYABLE = " †"
FOOTNOTE = ("\n† from an artifact older than the inputs it now keeps: the record holds every "
            "seed's outcome and the hashes of the spec, model and code, but `robustgait replay` "
            "cannot re-run it.\n")


def _mark(rec: dict[str, Any]) -> str:
    return "" if rec["provenance"].get("replayable") else NOT_REPLAYABLE


def magnitude_text(rec: dict[str, Any]) -> str:
    """The campaign's magnitude with its unit: '50 N', '6.25 cm'."""
    if rec["magnitude_field"] == "terrain_block_height_m":
        return f"{rec['magnitude'] * 100:g} cm"
    return f"{rec['magnitude']:g} N"


HEADER = (
    "| result | magnitude | controller | success, Wilson 95 % | paired: only this / only "
    "baseline, exact McNemar p |\n| --- | --- | --- | --- | --- |\n"
)


def render_table(records: list[dict[str, Any]]) -> str:
    """The markdown table of ``records``: one row per (record, controller)."""
    rows = [_row(r, c) for r in records for c in r.get("controllers", r["summary"])]
    note = FOOTNOTE if any(_mark(r) for r in records) else ""
    return HEADER + "\n".join(rows) + "\n" + note


def render_page(text: str, folder: Path) -> str:
    """``text`` with every results block's table rendered from its records (relative to
    ``folder``)."""

    def one(m: re.Match) -> str:
        files = m.group("files").split()
        if not files:
            raise RecordError("a results block names no record")
        recs = [read_record(folder / f) for f in files]
        return m.group(1) + render_table(recs) + m.group(4)

    def cell(m: re.Match) -> str:
        rec = read_record(folder / m.group("file"))
        c = m.group("controller")
        if c == "wall":
            return m.group(1) + wall_text(rec, m.group("file")) + m.group(5)
        if c == "magnitude":
            return m.group(1) + magnitude_text(rec) + m.group(5)
        if c not in rec["summary"]:
            raise RecordError(f"{m.group('file')} has no controller '{c}'")
        return m.group(1) + cell_text(rec["summary"][c]) + _mark(rec) + m.group(5)

    return render_facts(CELL.sub(cell, BLOCK.sub(one, text)), folder)


def wall_text(rec: dict[str, Any], name: str) -> str:
    """The campaign's wall time on its workers, from its trials' (``<!-- cell: FILE wall -->``):
    every recorded controller's trials, summed, over the workers."""
    w = rec.get("wall") or {}
    if not w:
        raise RecordError(f"{name} holds no trial times: write it again with `robustgait record` "
                          "(an artifact older than its stored records has none)")
    minutes = sum(w["trial_s"].values()) / w["workers"] / 60
    n = sum(s["n"] for s in rec["summary"].values())
    on = f"{n} trials on {w['workers']} worker{'s' if w['workers'] > 1 else ''}"
    return f"{minutes:.0f} min for {on}" if minutes >= 2 else f"{60 * minutes:.0f} s for {on}"


def cell_text(s: dict[str, Any]) -> str:
    """One controller's result inline: 'k/n = rate % [lo, hi]' and, against its baseline,
    'p = ...'."""
    text = f"{s['k']}/{s['n']} = {100 * s['rate']:.1f} % [{100 * s['ci_low']:.1f}, " \
        f"{100 * s['ci_high']:.1f}]"  # fmt: skip
    vs = s.get("vs")
    if vs is not None:
        text += f", p = {_p(vs['mcnemar_p'])}"
    return text


FIGURE = re.compile(r"<!-- figure: (?P<files>[^>]*?) -> (?P<png>\S+) -->")


def _figures(page: Path) -> list[tuple[Path, list[dict[str, Any]], str]]:
    """Each figure a page names: (its PNG, its records, the digest of their summaries)."""
    import hashlib

    out = []
    for m in FIGURE.finditer(page.read_text()):
        recs = [read_record(page.parent / f) for f in m.group("files").split()]
        body = json.dumps([[r["title"], r["magnitude"], r["summary"]] for r in recs],
                          sort_keys=True)  # fmt: skip
        png = Path(os.path.normpath(page.parent / m.group("png")))
        out.append((png, recs, hashlib.sha256(body.encode()).hexdigest()))
    return out


def _png_digest(png: Path) -> str:
    from PIL import Image

    try:
        with Image.open(png) as im:
            return str(im.text.get("Description", "")).removeprefix("robustgait records ")
    except OSError:
        return ""


def stale_figures(pages: list[Path]) -> list[Path]:
    """The figures the pages name whose PNG is missing or drawn from other records."""
    return [png for p in pages for png, _, d in _figures(p) if _png_digest(png) != d]


def render_figures(page: Path) -> list[Path]:
    """Draw the page's stale figures from their records; the PNGs written."""
    from robustgait.plots.results import records_figure

    out = []
    for png, recs, d in _figures(page):
        if _png_digest(png) != d:
            bars = [(f"{r['title']}, {magnitude_text(r)}: {c}", c, r["summary"][c])
                    for r in recs for c in r.get("controllers", r["summary"])]  # fmt: skip
            out.append(records_figure(bars, png, d))
    return out


def stale_pages(pages: list[Path]) -> list[Path]:
    """The pages whose tables differ from their records."""
    return [p for p in pages if render_page(p.read_text(), p.parent) != p.read_text()]

