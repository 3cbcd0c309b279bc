"""Result records and the pages rendered from them: a record's summary is what its per-seed
outcomes give, a page's tables are what its records give, and every committed page is."""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import pytest
from typer.testing import CliRunner

from robustgait.cli import app
from robustgait.validation.results import (
    RecordError,
    read_record,
    render_page,
    seed_list,
    seed_text,
    stale_figures,
    stale_pages,
)

ROOT = Path(__file__).resolve().parents[1]


def _run(*args: str):
    return CliRunner().invoke(app, [*args])


def test_a_record_holds_the_campaigns_outcomes_and_paired_summary(campaign, tmp_path) -> None:
    dest = tmp_path / "records" / "small.json"
    r = _run("record", str(campaign), str(dest), "--title", "small", "--baseline", "normal")
    assert r.exit_code == 0, r.output
    rec = read_record(dest)
    assert rec["command"].startswith("robustgait validate ") and "--trials 3" in rec["command"]
    prov = rec["provenance"]
    assert prov["replayable"] and set(prov["laws"]) == set(rec["outcomes"])
    with h5py.File(campaign) as h:
        for c, s in rec["summary"].items():
            assert (s["k"], s["n"]) == (h[c].attrs["successes"], h[c].attrs["trials"])
            assert rec["outcomes"][c]["seeds"] == seed_text(list(h[c]["seeds"][()]))
            if c != "normal":
                v = h[c]["vs_normal"].attrs
                assert (s["vs"]["only_this"], s["vs"]["only_baseline"]) == (
                    v["only_robust"], v["only_normal"])  # fmt: skip
                assert s["vs"]["mcnemar_p"] == pytest.approx(v["mcnemar_p"])
    # paired against a controller of another record, on the same seeds
    other = tmp_path / "records" / "other.json"
    r = _run("record", str(campaign), str(other), "--title", "h2 only", "--controller", "h2",
             "--baseline", "small.json:normal")  # fmt: skip
    assert r.exit_code == 0, r.output
    assert read_record(other)["summary"]["h2"]["vs"] == rec["summary"]["h2"]["vs"] | {
        "baseline": "small: normal"}  # fmt: skip


def test_seeds_are_stored_as_ranges() -> None:
    assert seed_text([0, 1, 2, 5, 7, 8]) == "0-2,5,7-8"
    assert seed_list("0-2,5,7-8") == [0, 1, 2, 5, 7, 8] and seed_list(seed_text([3])) == [3]


def test_a_hand_edited_record_does_not_read(campaign, tmp_path) -> None:
    dest = tmp_path / "r.json"
    assert _run("record", str(campaign), str(dest), "--title", "t").exit_code == 0
    rec = json.loads(dest.read_text())
    rec["summary"]["h2"]["k"] += 1
    dest.write_text(json.dumps(rec))
    with pytest.raises(RecordError, match="not what its per-seed outcomes give"):
        read_record(dest)


def test_a_page_is_rendered_from_its_records_and_checked(campaign, tmp_path) -> None:
    (tmp_path / "records").mkdir()
    assert _run("record", str(campaign), str(tmp_path / "records" / "a.json"), "--title",
                "tiny", "--baseline", "normal").exit_code == 0  # fmt: skip
    page = tmp_path / "page.md"
    page.write_text("# Page\n\n<!-- results: records/a.json -->\n| old |\n<!-- /results -->\n"
                    "h2 got <!-- cell: records/a.json h2 -->3/3<!-- /cell --> here, in "
                    "<!-- cell: records/a.json wall -->?<!-- /cell --> at "
                    "<!-- cell: records/a.json magnitude -->?<!-- /cell -->.\n")
    assert stale_pages([page]) == [page]
    r = _run("render", str(page), "--check")
    assert r.exit_code == 1 and "differs from its records" in r.output
    assert _run("render", str(page)).exit_code == 0
    text = page.read_text()
    assert "| tiny | 55 N | normal | " in text and "(vs normal)" in text and "| old |" not in text
    k = read_record(tmp_path / "records" / "a.json")["summary"]["h2"]["k"]
    assert f"h2 got <!-- cell: records/a.json h2 -->{k}/3 = " in text and ", p = " in text
    assert " s for 12 trials on 1 worker<!-- /cell --> at " in text  # 4 controllers x 3 seeds
    assert "magnitude -->55 N<!-- /cell -->." in text
    assert _run("render", str(page), "--check").exit_code == 0
    assert render_page(text, tmp_path) == text


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--controller", "rmpc3"], "did not run rmpc3"),
        (["--baseline", "nobody"], "has no controller 'nobody'"),
    ],
)
def test_bad_record_input_is_one_line(campaign, tmp_path, args, needle) -> None:
    r = _run("record", str(campaign), str(tmp_path / "r.json"), "--title", "t", *args)
    assert r.exit_code == 2 and r.output.count("\n") == 1 and needle in r.output, r.output
    assert not (tmp_path / "r.json").exists()


def test_every_committed_page_and_figure_is_what_its_records_give() -> None:
    pages = [ROOT / "README.md", *sorted((ROOT / "docs" / "results").glob("*.md"))]
    assert stale_pages(pages) == []
    assert stale_figures(pages) == []


def test_a_figure_is_drawn_from_its_records_and_found_stale(campaign, tmp_path) -> None:
    (tmp_path / "records").mkdir()
    rec_path = tmp_path / "records" / "a.json"
    assert _run("record", str(campaign), str(rec_path), "--title", "tiny").exit_code == 0
    page = tmp_path / "page.md"
    page.write_text("<!-- figure: records/a.json -> fig/a.png -->\n![a](fig/a.png)\n")
    assert stale_figures([page]) == [tmp_path / "fig" / "a.png"]  # not drawn yet
    r = _run("render", str(page))
    assert r.exit_code == 0 and "drew" in r.output, r.output
    png = tmp_path / "fig" / "a.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and stale_figures([page]) == []
    assert _run("render", str(page), "--check").exit_code == 0
    # the same record of fewer controllers is another figure
    assert _run("record", str(campaign), str(rec_path), "--title", "tiny", "--controller",
                "normal").exit_code == 0  # fmt: skip
    r = _run("render", str(page), "--check")
    assert r.exit_code == 1 and "not drawn from its records" in r.output


def test_a_result_that_cannot_be_replayed_is_marked(campaign, tmp_path) -> None:
    (tmp_path / "records").mkdir()
    dest = tmp_path / "records" / "old.json"
    assert _run("record", str(campaign), str(dest), "--title", "old").exit_code == 0
    rec = json.loads(dest.read_text())
    rec["provenance"]["replayable"] = False  # as written from an artifact without inputs
    dest.write_text(json.dumps(rec))
    text = render_page("<!-- results: records/old.json -->\n<!-- /results -->\n"
                       "<!-- cell: records/old.json h2 -->?<!-- /cell -->\n", tmp_path)  # fmt: skip
    assert "| old † | " in text and "† from an artifact older than" in text
    assert " †<!-- /cell -->" in text
