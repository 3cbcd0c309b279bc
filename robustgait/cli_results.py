"""The commands on results: ``replay`` re-runs an artifact's trials from its own inputs.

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

__all__ = ["replay"]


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
    i = r.inputs
    err.print(f"  replaying {r.path}: {i.plant} {i.scenario}, {len(names)} controllers x "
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
