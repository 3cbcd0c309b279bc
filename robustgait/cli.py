"""Command-line interface: thin typer commands over :mod:`robustgait.pipeline`.

Every command takes ``--set dotted.key=value`` overrides of spec fields and ``--out DIR``.
A user error (bad spec, missing or stale artifact, no orbit, failed solve) prints one line on
stderr and exits with code 2, leaving no partial artifact.
"""

from __future__ import annotations

import contextlib
import json
import sys
import time
from pathlib import Path
from typing import Annotated

import typer

from robustgait.cli_common import _fail, _message, _user_errors, err, invocation, out

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    help="H2- and H-infinity-optimal robust MPC gains for periodic quadruped gaits.",
)


def _version(value: bool) -> None:
    if value:
        from robustgait import __version__

        out.print(f"robustgait {__version__}")
        raise typer.Exit()


@app.callback()
def _main(
    version: Annotated[
        bool,
        typer.Option("--version", callback=_version, is_eager=True, help="print the version"),
    ] = False,
) -> None:
    """H2- and H-infinity-optimal robust MPC gains for periodic quadruped gaits."""


SetOpt = Annotated[
    list[str] | None,
    typer.Option("--set", help="override a spec field: dotted.key=value (repeatable)"),
]
OutOpt = Annotated[
    Path | None, typer.Option("--out", help="artifact folder (default artifacts/<gait-name>/)")
]
QPOpt = Annotated[
    str | None, typer.Option("--qp-solver", help="QP backend: daqp (default), piqp, clarabel")
]
SpecArg = Annotated[Path, typer.Argument(help="gait spec (TOML), e.g. gaits/trot_0p5.toml")]


def _load(spec_path: Path, sets: list[str] | None, extra: list[str]):
    from robustgait.spec import load_spec

    try:
        return load_spec(spec_path, list(sets or []) + extra)
    except _user_errors() as exc:
        _fail(_message(exc))


def _progress(msg: str) -> None:
    err.print(f"  {msg}", soft_wrap=True)


def _stage(stage: str, spec_path: Path, sets, out_dir, extra: list[str]) -> None:
    from robustgait.pipeline import default_out_dir, run_stage

    spec = _load(spec_path, sets, extra)
    folder = out_dir or default_out_dir(spec)
    try:
        path = run_stage(stage, spec, folder, str(spec_path), _progress)
    except _user_errors() as exc:
        _fail(_message(exc))
    out.print(f"wrote {path}")


def _extra(qp_solver: str | None = None, method: str | None = None) -> list[str]:
    extra = []
    if qp_solver:
        extra.append(f"mpc.qp_solver={qp_solver}")
    if method:
        extra.append(f"linearize.method={method}")
    return extra


@app.command()
def tune(spec: SpecArg, set_: SetOpt = None, out_dir: OutOpt = None, qp_solver: QPOpt = None):
    """Choose the nominal MPC's design by its certified closed-loop norm (writes tune.h5)."""
    _stage("tune", spec, set_, out_dir, _extra(qp_solver))


@app.command()
def gait(spec: SpecArg, set_: SetOpt = None, out_dir: OutOpt = None, qp_solver: QPOpt = None):
    """Find the nominal MPC's periodic orbit (writes gait.h5)."""
    _stage("gait", spec, set_, out_dir, _extra(qp_solver))


@app.command()
def linearize(
    spec: SpecArg,
    set_: SetOpt = None,
    out_dir: OutOpt = None,
    qp_solver: QPOpt = None,
    method: Annotated[
        str | None, typer.Option("--method", help="exact (default) or paper (eq. 29-30)")
    ] = None,
):
    """Closed-loop Jacobians along the orbit (writes linearize.h5)."""
    _stage("linearize", spec, set_, out_dir, _extra(qp_solver, method))


@app.command()
def floquet(spec: SpecArg, set_: SetOpt = None, out_dir: OutOpt = None, qp_solver: QPOpt = None):
    """Floquet transform and polytope vertices (writes floquet.h5)."""
    _stage("floquet", spec, set_, out_dir, _extra(qp_solver))


@app.command()
def synth(spec: SpecArg, set_: SetOpt = None, out_dir: OutOpt = None, qp_solver: QPOpt = None):
    """H2 and H-infinity gains from the LMIs of Theorem 3, certified (writes synth.h5)."""
    _stage("synth", spec, set_, out_dir, _extra(qp_solver))


@app.command()
def run(
    spec: SpecArg,
    set_: SetOpt = None,
    out_dir: OutOpt = None,
    qp_solver: QPOpt = None,
    method: Annotated[str | None, typer.Option("--method", help="exact or paper")] = None,
    force: Annotated[bool, typer.Option("--force", help="redo every stage")] = False,
):
    """Run every stage that is missing or stale, in order."""
    from robustgait.pipeline import default_out_dir, run_pipeline

    s = _load(spec, set_, _extra(qp_solver, method))
    folder = out_dir or default_out_dir(s)
    try:
        report = run_pipeline(s, folder, force, str(spec), _progress)
    except _user_errors() as exc:
        _fail(_message(exc))
    for stage, status, secs in report:
        out.print(f"{stage:10s} {status:8s} {secs:6.1f} s")
    out.print(f"artifacts in {folder}")


@app.command()
def validate(
    ctx: typer.Context,
    spec: SpecArg,
    scenario: Annotated[
        # "\\[" : rich would read "[scenarios.NAME]" in a help text as markup and drop it
        str, typer.Option("--scenario", help="NAME of a \\[scenarios.NAME] table of the spec")
    ],
    plant: Annotated[str, typer.Option("--plant", help="srb (template) or mujoco (or a1)")] = "srb",
    controller: Annotated[
        str,
        typer.Option(
            "--controller",
            help="normal, h2, hinf, damper, h2_periodic (the least-norm correction), h2_foothold "
            "(it, with a touchdown offset as a second input), h2_velocity (it, as a change of "
            "the tracked velocity), observer (the normal MPC predicting with an estimated "
            "force), h2_observer (it, with a force term designed on that loop), lean (the "
            "normal MPC whose landing feet lean against an estimated force), h2_observer_lean "
            "(h2_observer with that lean), rmpc2, rmpc3 (after train-rmpc), a comma-separated "
            "list, or all (the first four)",
        ),
    ] = "all",
    sweep: Annotated[
        str | None, typer.Option("--sweep", help="'peak': largest survivable push per axis")
    ] = None,
    trials: Annotated[
        int | None,
        typer.Option("--trials", help="paired seeded trials per controller (a campaign)"),
    ] = None,
    seed: Annotated[
        int | None, typer.Option("--seed", help="first seed of a campaign (default 0)")
    ] = None,
    workers: Annotated[
        int | None, typer.Option("--workers", help="campaign processes (default: all cores)")
    ] = None,
    scheduler: Annotated[
        str | None, typer.Option("--scheduler", help="run on a Dask cluster: tcp://HOST:PORT")
    ] = None,
    cluster: Annotated[
        str | None, typer.Option("--cluster", help="'local': start a Dask LocalCluster")
    ] = None,
    calibrate: Annotated[
        bool,
        typer.Option("--calibrate", help="bisect the magnitude to 20-60 % normal-MPC success"),
    ] = False,
    calibrate_trials: Annotated[
        int | None,
        typer.Option("--calibrate-trials", help="seeds per calibration magnitude (default 10)"),
    ] = None,
    model: Annotated[
        Path | None, typer.Option("--model", help="another MJCF for [model] (mujoco)")
    ] = None,
    video: Annotated[
        Path | None,
        typer.Option("--video", help="render FILE-<controller>.mp4 per controller (a1)"),
    ] = None,
    video_size: Annotated[
        str | None, typer.Option("--video-size", help="WIDTHxHEIGHT of --video (default 320x240)")
    ] = None,
    viewer: Annotated[bool, typer.Option("--viewer", help="open MuJoCo's viewer (a1)")] = False,
    force: Annotated[
        bool, typer.Option("--force", help="replace a single run's artifact of other inputs")
    ] = False,
    set_: SetOpt = None,
    out_dir: OutOpt = None,
):
    """Closed-loop validation: the robust law (eq. 22) against the normal MPC."""
    from robustgait.pipeline import default_out_dir, run_validate
    from robustgait.validation.laws import ALL
    from robustgait.validation.request import make_request

    s = _load(spec, set_, [])
    folder = out_dir or default_out_dir(s)
    names = (
        ALL
        if controller == "all"
        else tuple(dict.fromkeys(n.strip() for n in controller.split(",")))
    )
    try:
        if sweep not in (None, "peak"):
            _fail(f"--sweep {sweep}: the only sweep is 'peak'")
        if sweep and trials is not None:
            _fail("--sweep and --trials exclude each other: pick one")
        request = make_request(
            plant=plant, mode="sweep" if sweep else ("trials" if trials is not None else None),
            scenario=scenario, controllers=names, seed=seed, trials=trials, workers=workers,
            scheduler=scheduler, cluster=cluster, calibrate=calibrate or None,
            calibrate_trials=calibrate_trials, model_path=None if model is None else str(model),
            video=None if video is None else str(video), video_size=video_size,
            viewer=viewer or None, command=invocation(ctx),
        )  # fmt: skip
        if video is not None:
            from robustgait.sim.video import check_video_writer

            check_video_writer(video)
        with _progress_bar() as bar:
            path, _root = run_validate(
                s, folder, request, str(spec), _progress, _CampaignProgress(bar, names), force
            )
    except _user_errors() as exc:
        _fail(_message(exc))
    out.print(f"wrote {path}")


PLAIN_EVERY_TRIALS = 10  # without a terminal: a progress line per this many trials ...
PLAIN_EVERY_S = 60.0  # ... or per this many seconds, whichever comes first


class _CampaignProgress:
    """A rich bar per campaign phase: ETA and the running success of each controller.

    Without a terminal (``bar`` None: a log file, CI, a batch job) the bar would show nothing
    until the end; then one line goes to ``write`` per :data:`PLAIN_EVERY_TRIALS` trials or
    :data:`PLAIN_EVERY_S` seconds, with the running counts.
    """

    def __init__(self, bar, names: tuple[str, ...], write=None, clock=time.monotonic) -> None:
        self.bar, self.names = bar, names
        self.tasks: dict[str, int] = {}
        self.write = write or _progress
        self.clock = clock
        self.plain: dict[str, tuple[int, int, float]] = {}  # label -> (total, done, time)

    def __call__(self, label, rec, records, total) -> None:
        done = [r for r in records.values() if r.controller in self.names]
        rates = []
        for n in self.names:
            mine = [r.survived for r in done if r.controller == n]
            if mine:
                rates.append(f"{n} {sum(mine)}/{len(mine)}")
        if self.bar is None:
            self._line(label, rec is None, len(done), total, " ".join(rates))
            return
        if rec is None:  # (re)start: the records on disk are not this run's speed
            total = total or len(done) + 1
            if label in self.tasks:
                self.bar.reset(self.tasks[label], total=total, completed=len(done))
            else:
                self.tasks[label] = self.bar.add_task(label, total=total, completed=len(done))
        task = self.tasks[label]
        self.bar.update(
            task, completed=len(done), description=f"{label}: {' '.join(rates) or 'starting'}"
        )

    def _line(self, label: str, start: bool, done: int, total: int | None, rates: str) -> None:
        now = self.clock()
        if start or label not in self.plain:
            self.plain[label] = (total or 0, done, now)
            self.write(f"{label}: {done}/{total or '?'} trials done{'; ' + rates if rates else ''}")
            return
        total_, last, t_last = self.plain[label]
        if done - last >= PLAIN_EVERY_TRIALS or now - t_last >= PLAIN_EVERY_S or done == total_:
            self.plain[label] = (total_, done, now)
            self.write(f"{label}: {done}/{total_ or '?'} trials done; {rates}")


def _progress_bar(console=None):
    """The campaign's bar on ``console`` (stderr), or None when that is not a terminal."""
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    console = console or err
    if not console.is_terminal:
        return contextlib.nullcontext(None)
    return Progress(
        # markup off: a description is plain text, as the console's (no "[...]" eaten)
        TextColumn("{task.description}", markup=False),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TextColumn("ETA", markup=False),
        TimeRemainingColumn(),
        console=console,
        transient=True,
    )


@app.command("train-rmpc")
def train_rmpc(
    spec: SpecArg,
    vertices: Annotated[int, typer.Option("--vertices", help="p: 2 or 3 learned vertices")] = 3,
    seed: Annotated[int, typer.Option("--seed", help="training seed (rmpc.seed)")] = 0,
    set_: SetOpt = None,
    out_dir: OutOpt = None,
):
    """Train the RL-based robust MPC's vertex network on the A1 (PPO; resumable); writes
    rmpc<p>-seed<s>.h5 and its learning curve. Needs the rl extra: pip install -e '.\\[rl]'."""
    from robustgait.pipeline import default_out_dir
    from robustgait.pipeline import train_rmpc as run_training

    if vertices not in (2, 3):
        _fail(f"--vertices {vertices}: the comparison has 2 or 3 vertices; pass 2 or 3")
    s = _load(spec, set_, [f"rmpc.seed={seed}"])
    try:
        import stable_baselines3  # noqa: F401
    except ImportError:
        _fail("train-rmpc needs stable-baselines3 and torch; run pip install -e '.[rl]'")
    folder = out_dir or default_out_dir(s)
    bar = _progress_bar()
    with bar if bar is not None else contextlib.nullcontext() as prog:
        total = s.rmpc.total_timesteps
        task = prog.add_task(f"train rmpc{vertices}", total=total) if prog else None
        last, ended = [0.0], [False]

        def progress(done: int, total: int, curve) -> None:
            if prog is not None:
                prog.update(task, completed=done)
            elif not ended[0] and (time.monotonic() - last[0] > 30 or done >= total):
                # one line per 30 s, and one at the budget: PPO ends its last rollout past it
                last[0], ended[0] = time.monotonic(), done >= total
                tail = curve.lengths_s[-20:]
                mean = sum(tail) / len(tail) if tail else float("nan")
                _progress(f"train rmpc{vertices}: {done}/{total} steps, {len(curve.returns)} "
                          f"episodes, mean length of the last 20 {mean:.1f} s")  # fmt: skip

        try:
            path = run_training(s, folder, vertices, str(spec), progress)
        except _user_errors() as exc:
            _fail(_message(exc))
    out.print(f"wrote {path}")


@app.command()
def scenarios(spec: SpecArg, set_: SetOpt = None):
    """List the spec's scenarios: kind, magnitude, duration, terrain and payload."""
    s = _load(spec, set_, [])
    if not s.scenarios:
        out.print(f"{spec} defines no scenarios; add a [scenarios.NAME] table")
        return
    for name, sc in sorted(s.scenarios.items()):
        out.print(f"{name:18s} {_scenario_summary(sc)}", soft_wrap=True)


def _scenario_summary(sc) -> str:
    parts = [f"{sc.kind:12s}"]
    if sc.kind == "push":
        parts.append(f"peak_N = {sc.peak_N:g} along {sc.axis}, {sc.start_s:g}-{sc.end_s:g} s")
    elif sc.kind == "random_force":
        parts.append(f"max_N = {sc.max_N:g}, correlation {sc.correlation_time_s:g} s")
    if sc.terrain:
        parts.append(
            f"terrain_block_height_m = {sc.terrain_block_height_m:g} over "
            f"{sc.terrain_length_m:g} m (a1)"
        )
    if sc.payload_kg:
        parts.append(f"payload {sc.payload_kg:g} kg (a1)")
    parts.append(f"{sc.duration_s:g} s")
    return "; ".join(parts)


@app.command()
def inspect(
    file: Annotated[Path, typer.Argument(help="an artifact (.h5)")],
    as_json: Annotated[bool, typer.Option("--json", help="machine-readable output")] = False,
    spec: Annotated[
        bool, typer.Option("--spec", help="also print the resolved spec (spec_json)")
    ] = False,
):
    """Print an artifact's provenance, attributes and datasets (scalars and small arrays with
    their values)."""
    from robustgait.artifacts import describe

    try:
        info = describe(file, with_spec=spec)
    except _user_errors() as exc:
        _fail(_message(exc))
    if as_json:
        sys.stdout.write(json.dumps(info, indent=2, sort_keys=True, default=str) + "\n")
        return
    _print_group(info, "")
    if spec:
        out.print(f"spec_json = {info['spec_json']}", soft_wrap=True)


def _print_group(info: dict, indent: str) -> None:
    for k, v in info["attrs"].items():
        out.print(f"{indent}@{k} = {v}", soft_wrap=True)
    for name, d in info["datasets"].items():
        units = f" [{d['units']}]" if "units" in d else ""
        value = f" = {d['value']}" if "value" in d else ""
        out.print(f"{indent}{name}: {tuple(d['shape'])} {d['dtype']}{units}{value}", soft_wrap=True)
    for name, sub in info["groups"].items():
        out.print(f"{indent}{name}/")
        _print_group(sub, indent + "  ")


from robustgait.cli_results import record, render, replay  # noqa: E402
from robustgait.cli_robot import model_app, robot_app  # noqa: E402

app.add_typer(model_app, name="model")
app.add_typer(robot_app, name="robot")
app.command("replay")(replay)
app.command("record")(record)
app.command("render")(render)


def main() -> None:  # pragma: no cover
    app()
