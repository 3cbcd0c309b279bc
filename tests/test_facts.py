"""Fact records: a stage artifact's scalars recorded as they are stored, rendered into a table
and inline, and a changed fact caught; and every table of every committed page is rendered from
a record."""

from __future__ import annotations

import json
import re
from pathlib import Path

import h5py
import pytest
from typer.testing import CliRunner

from robustgait.cli import app
from robustgait.validation.facts import FactsError, read_facts, render_facts
from robustgait.validation.results import read_record, stale_pages

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs" / "results").glob("*.md"))]


def _run(*args: str):
    return CliRunner().invoke(app, [*args])


def _record(pipeline: Path, dest: Path) -> dict:
    arts = [str(pipeline / f"{s}.h5") for s in ("tune", "gait", "synth")]
    r = _run("record", *arts, str(dest), "--title", "paper A1", "--command", "robustgait run X")
    assert r.exit_code == 0, r.output
    return read_facts(dest)


def test_facts_are_the_artifacts_own_values(pipeline, tmp_path) -> None:
    rec = _record(pipeline, tmp_path / "f.json")
    f = rec["facts"]
    with h5py.File(pipeline / "synth.h5") as h:
        assert f["synth.h2.mu"] == h["h2"].attrs["mu"]
        assert f["synth.hinf.periodic_spectral_radius"] == h["hinf"].attrs[
            "periodic_spectral_radius"]  # fmt: skip
        assert f["synth.h2.vertex_norm_sq"] == h["h2"]["vertex_norm_sq"][()].tolist()
    with h5py.File(pipeline / "gait.h5") as h:
        assert f["gait.constraint_margin"] == h.attrs["constraint_margin"]
        spec = json.loads(h.attrs["spec_json"])
    assert f["spec.robot.mass_kg"] == spec["robot"]["mass_kg"]
    assert f["spec.mpc.Q_diag"] == spec["mpc"]["Q_diag"]
    assert rec["command"] == "robustgait run X" and set(rec["provenance"]) == {
        "tune", "gait", "synth"}  # fmt: skip
    assert all(len(p["sha256"]) == 64 for p in rec["provenance"].values())


def test_a_page_renders_facts_and_catches_a_changed_one(pipeline, tmp_path) -> None:
    (tmp_path / "records").mkdir()
    rec = _record(pipeline, tmp_path / "records" / "f.json")
    page = tmp_path / "page.md"
    page.write_text(
        "<!-- facts: records/f.json | design={title} | H2 μ={synth.h2.mu:.4g} | "
        "margin={gait.constraint_margin:.1f} N | Q_v={spec.mpc.Q_diag[3]:.0f} -->\n| old |\n"
        "<!-- /facts -->\n"
        "ρ is <!-- fact: records/f.json {synth.h2.periodic_spectral_radius:.3f} -->?"
        "<!-- /fact -->.\n"
    )
    assert stale_pages([page]) == [page]
    assert _run("render", str(page)).exit_code == 0
    text = page.read_text()
    mu, margin = rec["facts"]["synth.h2.mu"], rec["facts"]["gait.constraint_margin"]
    q_v = rec["facts"]["spec.mpc.Q_diag"][3]
    assert f"| paper A1 | {mu:.4g} | {margin:.1f} N | {q_v:.0f} |" in text and "| old |" not in text
    rho = rec["facts"]["synth.h2.periodic_spectral_radius"]
    assert f"-->{rho:.3f}<!-- /fact -->" in text
    assert _run("render", str(page), "--check").exit_code == 0
    # a re-measured fact makes the page stale
    rec["facts"]["gait.constraint_margin"] = margin + 1.0
    (tmp_path / "records" / "f.json").write_text(json.dumps(rec))
    r = _run("render", str(page), "--check")
    assert r.exit_code == 1 and "differs from its records" in r.output


def test_bad_fact_input_is_one_line(pipeline, campaign, tmp_path) -> None:
    r = _run("record", str(pipeline / "synth.h5"), str(tmp_path / "f.json"), "--title", "t")
    assert r.exit_code == 2 and "pass --command" in r.output and r.output.count("\n") == 1
    r = _run("record", str(campaign), str(pipeline / "synth.h5"), str(tmp_path / "f.json"),
             "--title", "t", "--command", "c")  # fmt: skip
    assert r.exit_code == 2 and "campaign artifact" in r.output, r.output
    assert not (tmp_path / "f.json").exists()
    _record(pipeline, tmp_path / "f.json")
    with pytest.raises(FactsError, match="has no fact 'synth.h2.nothing'"):
        render_facts("<!-- fact: f.json {synth.h2.nothing} -->x<!-- /fact -->", tmp_path)


SPAN = re.compile(r"<!-- (cell|fact): .*? -->.*?<!-- /(cell|fact) -->")
BLOCKS = re.compile(r"<!-- (results|facts): .*?<!-- /(results|facts) -->", re.S)
# not measurements: code, links, references (trap 6, traps 1, 2, §3, eq. (30), Fig. 10), names
# with a digit (H2, h2_observer, Λ_0); a number in scientific notation is a measurement
NOT_NUMBERS = re.compile(
    r"`[^`]*`|\]\([^)]*\)|(?:[Tt]raps?|§|eq\.|Eq\.|Fig\.|Figs\.|Theorem|Assumption) ?\(?\d+\)?"
    r"(?:[,–-] ?\d+)*|\b(?!\d+(?:\.\d+)?e[+-]?\d+\b)\w*[^\W\d]\w*"
)


def unrecorded_rows(text: str) -> list[str]:
    """The table rows of ``text`` outside a rendered block with a measured number, beyond
    their first column, that no rendered cell gives."""
    rows = []
    for line in BLOCKS.sub("", text).splitlines():
        if not line.startswith("|") or set(line) <= set("|- "):
            continue
        cells = NOT_NUMBERS.sub("", SPAN.sub("", line)).strip("|").split("|")[1:]
        if any(re.search(r"[0-9]", c) for c in cells):
            rows.append(line)
    return rows


def test_the_unrecorded_row_check_sees_a_number() -> None:
    assert unrecorded_rows("| a | b |\n| --- | --- |\n| x | 3/4 |\n") == ["| x | 3/4 |"]
    assert unrecorded_rows("| x | <!-- fact: f.json {k} -->3<!-- /fact --> N |\n") == []
    assert unrecorded_rows("| x | H2 and h2_observer (trap 6, eq. (30), `a=1`) |\n") == []
    assert unrecorded_rows("| x | gamma 1e4 |\n") == ["| x | gamma 1e4 |"]


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.name)
def test_every_table_of_a_committed_page_is_rendered_from_a_record(page) -> None:
    rows = unrecorded_rows(page.read_text())
    assert rows == [], f"{page.name}: {len(rows)} table rows with numbers no record gives"


def test_every_committed_record_reads() -> None:
    for rec in sorted((ROOT / "docs" / "results" / "records").glob("*.json")):
        kind = json.loads(rec.read_text())["schema"]
        read_facts(rec) if kind == "robustgait/facts" else read_record(rec)
