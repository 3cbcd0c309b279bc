"""The commands on results: ``replay`` re-runs an artifact's trials from its own inputs;
``record`` writes a campaign's result record; ``render`` rewrites the docs' tables from the
records (:mod:`robustgait.validation.results`).

``robustgait replay ARTIFACT [--seeds K | --seed S] [--controller C]`` prints one line per
trial, then the verdict: exit 0 when every replayed field equals the artifact's, 1 when one
differs (naming the first input that differs from today's environment), 2 for an artifact,
seed or controller it cannot replay.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from robustgait.cli_common import _fail, _message, _user_errors, err, out

__all__ = ["record", "render", "replay"]


def replay(
    artifact: Annotated[Path, typer.Argument(help="a validate artifact (validate/*.h5)")],
    seeds: Annotated[
        int | None, typer.Option("--seeds", help="replay the first K seeds (default: all)")
    ] = None,
    seed: Annotated[int | None, typer.Option("--seed", help="replay this seed only")] = None,
    controller: Annotated[
        list[str] | None, typer.Option("--controller", help="replay this controller (repeatable)")
    ] = None,
    workers: Annotated[
        int | None, typer.Option("--workers", help="processes for a campaign (default: cores)")
    ] = None,
):
    """Re-run an artifact's trials from its own inputs; compare every field (exit 1 if any
    differs)."""
    from robustgait.validation import replay as rp

    if seeds is not None and seed is not None:
        _fail("pass --seeds K or --seed S, not both")
    names: list[str] = []
    for c in controller or []:
        names += [n for n in c.split(",") if n]
    try:
        r = rp.open_replay(artifact)
        names, chosen = rp.chosen(r, names, seeds, seed)
    except _user_errors() as exc:
        _fail(_message(exc))
    i, p = r.inputs, r.inputs.plan
    err.print(f"  replaying {r.path}: {p.plant} {p.scenario_name}, {len(names)} controllers x "
              f"{len(chosen)} seeds, from its own laws and model", soft_wrap=True)  # fmt: skip
    err.print(f"  recorded by: {i.command}", soft_wrap=True)
    done = [0]

    def one(label: str, diffs) -> None:
        done[0] += 1
        verdict = "same" if not diffs else f"DIFFERS in {', '.join(d.field for d in diffs)}"
        out.print(f"{label}: {verdict}", soft_wrap=True)

    try:
        if r.mode == "trials":
            from robustgait.validation.executors import ProcessExecutor

            ex = ProcessExecutor(workers)
            try:
                diffs = rp.replay_trials(
                    r, names, chosen, ex.map_unordered,
                    lambda rec, d: one(f"{rec.controller} seed {rec.seed}", d),
                )  # fmt: skip
            finally:
                ex.close()
        else:
            diffs = rp.replay_single(r, names, lambda c, d: one(f"{c} (single run)", d))
    except _user_errors() as exc:
        _fail(_message(exc))
    if not diffs:
        out.print(f"replayed {done[0]} trials: every field as recorded")
        return
    trials = len({(d.controller, d.seed) for d in diffs})
    out.print(f"{trials} of {done[0]} trials differ; first: {diffs[0].line()}", soft_wrap=True)
    changes = rp.environment_changes(i)
    if changes:
        more = f" (and {len(changes) - 1} more)" if len(changes) > 1 else ""
        out.print(f"first input that differs from today's: {changes[0]}{more}", soft_wrap=True)
    else:
        out.print("no input differs from today's (commit, versions, BLAS kernel, model): the "
                  "trials are not deterministic; please report this", soft_wrap=True)  # fmt: skip
    raise typer.Exit(1)


def record(
    artifacts: Annotated[
        list[Path],
        typer.Argument(help="a campaign artifact (validate/*-trials.h5), or stage artifacts and "
                       "single runs (tune.h5 gait.h5 synth.h5 validate/a1-flat.h5 ...)"),
    ],
    dest: Annotated[Path, typer.Argument(help="the record to write (docs/results/records/*.json)")],
    title: Annotated[str, typer.Option("--title", help="the result's name in its tables")],
    baseline: Annotated[
        str | None,
        typer.Option("--baseline", help="pair against a controller, or OTHER.json:controller"),
    ] = None,
    controller: Annotated[
        list[str] | None, typer.Option("--controller", help="record only these (repeatable)")
    ] = None,
    command: Annotated[
        str | None, typer.Option("--command", help="the command that made the artifacts, where "
                                 "they do not say")
    ] = None,
):
    """Write a record: of a campaign (command, provenance, per-seed outcomes, summary), or the
    facts of stage artifacts and single runs (every scalar they hold)."""
    from robustgait.validation.facts import facts_record
    from robustgait.validation.results import is_campaign, result_record, write_record

    names = [n for c in controller or [] for n in c.split(",") if n]
    try:
        if len(artifacts) == 1 and is_campaign(artifacts[0]):
            rec = result_record(artifacts[0], title, dest, baseline, names or None, command)
        else:
            if baseline or names:
                _fail("--baseline and --controller are for a campaign artifact alone")
            rec = facts_record(artifacts, title, command)
    except (OSError, *_user_errors()) as exc:
        _fail(_message(exc))
    write_record(rec, dest)
    for c, s in rec.get("summary", {}).items():
        out.print(f"{c}: {s['k']}/{s['n']} [{s['ci_low']:.3f}, {s['ci_high']:.3f}]")
    if "facts" in rec:
        out.print(f"{len(rec['facts'])} facts from {', '.join(rec['provenance'])}")
    out.print(f"wrote {dest}")


def render(
    pages: Annotated[
        list[Path] | None, typer.Argument(help="pages (default: README.md, docs/results/*.md)")
    ] = None,
    check: Annotated[
        bool, typer.Option("--check", help="change nothing; exit 1 if a table is stale")
    ] = False,
):
    """Rewrite every results table of the pages from its records."""
    from robustgait.files import write_text_atomic
    from robustgait.validation.results import (
        render_figures,
        render_page,
        stale_figures,
        stale_pages,
    )

    files = list(pages or [Path("README.md"), *sorted(Path("docs/results").glob("*.md"))])
    try:
        stale, figures = stale_pages(files), stale_figures(files)
    except (OSError, *_user_errors()) as exc:
        _fail(_message(exc))
    if check:
        for p in stale:
            out.print(f"{p}: a table differs from its records; run `robustgait render {p}`",
                      soft_wrap=True)
        for f in figures:
            out.print(f"{f}: not drawn from its records; run `robustgait render`", soft_wrap=True)
        if stale or figures:
            raise typer.Exit(1)
        out.print(f"{len(files)} pages: every table and figure as its records give")
        return
    for p in stale:
        write_text_atomic(p, render_page(p.read_text(), p.parent))
        out.print(f"rendered {p}")
    for p in files:
        for f in render_figures(p):
            out.print(f"drew {f}")
