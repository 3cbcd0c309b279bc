"""Campaign throughput on this machine, printed by `make bench`.

Runs a small paired A1 campaign (random forces, the process pool over every core), and
reports the throughput as simulated seconds per wall second summed over all workers, and
from it the estimated wall time of the paper's Fig. 6 campaign: 300 seeds x 3 controllers x
30 s = 900 runs of 30 s (an upper bound: failed runs stop early). Worker start-up is included
in the wall time, as it is in a real campaign.

    .venv/bin/python bench/bench_campaign.py [--seeds 2] [--duration 6] [--workers N]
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
FIG6_RUNS, FIG6_S = 900, 30.0


def bench_campaign(seeds: int = 2, duration_s: float = 6.0, workers: int | None = None) -> dict:
    from robustgait.pipeline import load_laws
    from robustgait.spec import load_spec
    from robustgait.validation.campaign import Plan, run_campaign
    from robustgait.validation.executors import ProcessExecutor
    from robustgait.validation.laws import CONTROLLERS
    from robustgait.validation.records import RecordStore

    spec = load_spec(SPEC, [f"scenarios.random_force.duration_s={duration_s}"])
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        exe = Path(sys.executable).with_name("robustgait")
        subprocess.run([str(exe), "run", str(SPEC), "--out", tmp], check=True, capture_output=True)
        laws, arts = load_laws(spec, out, CONTROLLERS)
        mag = spec.scenario("random_force").max_N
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
        "fig6_hours": FIG6_RUNS * FIG6_S / rate / 3600.0,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--duration", type=float, default=6.0)
    ap.add_argument("--workers", type=int, default=None)
    a = ap.parse_args()
    r = bench_campaign(a.seeds, a.duration, a.workers)
    print(
        f"Campaign throughput (A1, random_force, {r['trials']} trials of {a.duration:g} s, "
        f"process pool, {r['workers']} workers)\n"
        f"  {r['simulated_s']:.1f} simulated s in {r['wall_s']:.1f} wall s: "
        f"{r['throughput']:.2f} simulated s per wall s over all workers "
        f"({r['trial_cpu_per_sim_s']:.2f} wall s per simulated s inside one trial)\n"
        f"  Fig. 6 ({FIG6_RUNS} runs x {FIG6_S:g} s) on this machine: about "
        f"{r['fig6_hours']:.1f} h"
    )


if __name__ == "__main__":
    main()
