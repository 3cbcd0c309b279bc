"""Campaign throughput on this machine, printed by `make bench`.

Runs a small A1 campaign of one controller (random forces, the process pool over every core),
and reports the throughput as simulated seconds per wall second summed over all workers, and
from it the estimated wall time of one controller's Fig. 6 campaign: 300 seeds x 30 s (an
upper bound: failed runs stop early). Worker start-up is included in the wall time, as it is
in a real campaign. Target: <= 8 min on 2 workers.

    .venv/bin/python bench/bench_campaign.py [--seeds 4] [--duration 30] [--workers N]
        [--controller normal]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "gaits" / "trot_0p5.toml"
FIG6_RUNS, FIG6_S = 300, 30.0  # one controller's Fig. 6 campaign


def bench_campaign(
    seeds: int = 4,
    duration_s: float = 30.0,
    workers: int | None = None,
    controller: str = "normal",
    max_N: float | None = 50.0,
) -> dict:
    """``max_N``: the random force's bound (50 N, which the shipped MPC survives 300 of 300
    times, so every trial runs its full length as in Fig. 6); None: the spec's."""
    from robustgait.pipeline import load_laws
    from robustgait.spec import load_spec
    from robustgait.validation.campaign import Plan, run_campaign
    from robustgait.validation.executors import ProcessExecutor
    from robustgait.validation.records import RecordStore

    spec = load_spec(SPEC, [f"scenarios.random_force.duration_s={duration_s}"])
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        exe = Path(sys.executable).with_name("robustgait")
        subprocess.run([str(exe), "run", str(SPEC), "--out", tmp], check=True, capture_output=True)
        laws, arts = load_laws(spec, out, (controller,))
        mag = spec.scenario("random_force").max_N if max_N is None else max_N
        plan = Plan(spec, "a1", "random_force", laws, arts["gait"]["z_aug"][0],
                    list(range(seeds)), mag)  # fmt: skip
        ex = ProcessExecutor(workers)
        t0 = time.perf_counter()
        recs = run_campaign(plan, RecordStore(out / "campaign", plan.key()), ex)
        wall = time.perf_counter() - t0
    sim = sum(r.simulated_s for r in recs.values())
    rate = sim / wall
    return {
        "trials": len(recs),
        "workers": ex.workers,
        "simulated_s": sim,
        "wall_s": wall,
        "throughput": rate,
        "trial_cpu_per_sim_s": sum(r.wall_s for r in recs.values()) / sim,
        "fig6_min": FIG6_RUNS * FIG6_S / rate / 60.0,
        "survived": sum(bool(r.survived) for r in recs.values()),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=4)
    ap.add_argument("--duration", type=float, default=30.0)
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--controller", default="normal")
    ap.add_argument("--max-n", type=float, default=50.0, help="random force bound (N)")
    a = ap.parse_args()
    r = bench_campaign(a.seeds, a.duration, a.workers, a.controller, a.max_n)
    print(
        f"Campaign throughput (A1, random_force {a.max_n:g} N, {a.controller}, {r['trials']} "
        f"trials of {a.duration:g} s, {r['survived']} survived, process pool, "
        f"{r['workers']} workers)\n"
        f"  {r['simulated_s']:.1f} simulated s in {r['wall_s']:.1f} wall s: "
        f"{r['throughput']:.2f} simulated s per wall s over all workers "
        f"({r['trial_cpu_per_sim_s']:.2f} wall s per simulated s inside one trial)\n"
        f"  one controller's Fig. 6 ({FIG6_RUNS} runs x {FIG6_S:g} s) on this machine: about "
        f"{r['fig6_min']:.1f} min"
    )


if __name__ == "__main__":
    main()
