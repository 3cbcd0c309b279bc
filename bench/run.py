"""Benchmarks (printed figures, not timed tests): `make bench`.

1. MPC build + solve per QP backend on the default gait's orbit states (median, p99), Python
   included. Target: <= 150 us median with daqp.
2. Wall time of each stage and of the whole `robustgait run --force` on the default gait, with
   numba's cache empty as on a fresh clone. Targets: tune <= 15 s, synth <= 8 s,
   every stage together <= 25 s on the 2-core machine.
3. `bench_wbc.py`: the WBC alone, standing.
4. `bench_a1.py`: the full-order loop on flat ground with campaign logging, per component, as
   ratios to a bare mj_step and to plain daqp calls in the same run.
5. `bench_campaign.py`: campaign throughput and the estimated wall time of Fig. 6.
6. `bench_tune.py`: the tune stage cold and warm (``--against REF``: beside another commit's
   search, evaluation by evaluation).
7. `bench_rmpc.py`: the RL-based robust MPC's QP and sample times against the normal MPC's,
   on the paper's configuration (the comparison of Fig. 10 reports 4.2 / 10.9 ms).

The machine is shared and noisy: read medians and ratios from one run.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "gaits" / "trot_0p5.toml"


def bench_mpc(repeats: int = 20) -> None:
    from robustgait.analysis.orbit import find_orbit
    from robustgait.assemble import convex_mpc, orbit_settings, template_loop
    from robustgait.control.qp import BACKENDS
    from robustgait.model.srb import NX
    from robustgait.spec import load_spec

    spec = load_spec(SPEC)
    loop = template_loop(spec)
    orbit = find_orbit(loop, orbit_settings(spec))
    print("MPC build + solve on the 60 orbit states x", repeats, "(microseconds)")
    print(f"  {'backend':10s} {'median':>8s} {'p99':>8s} {'build':>8s} {'qp only':>8s}")
    for backend in BACKENDS:
        mpc = convex_mpc(spec, backend)
        total, build, qp = [], [], []
        for _ in range(repeats):
            for k in range(loop.M):
                x, st = orbit.Z[k, :NX], orbit.Z[k, NX:].reshape(2, 2)
                t0 = time.perf_counter()
                sol = mpc.solve(k, x, st)
                total.append(time.perf_counter() - t0)
                qp.append(sol.qp.solve_time_s)
                t0 = time.perf_counter()
                mpc.build(k, x, st)
                build.append(time.perf_counter() - t0)
        us = 1e6
        print(
            f"  {backend:10s} {np.median(total) * us:8.1f} {np.percentile(total, 99) * us:8.1f}"
            f" {np.median(build) * us:8.1f} {np.median(qp) * us:8.1f}"
        )


def bench_pipeline(record: Path | None = None) -> None:
    from robustgait.artifacts import load

    exe = Path(sys.executable).with_name("robustgait")
    with tempfile.TemporaryDirectory() as out:
        t0 = time.perf_counter()
        subprocess.run(
            [str(exe), "run", str(SPEC), "--out", out, "--force"],
            check=True,
            capture_output=True,
            env={**os.environ, "NUMBA_CACHE_DIR": str(Path(out) / "numba")},
        )
        wall = time.perf_counter() - t0
        print("\nStage wall times, default gait, numba's cache empty (s)")
        total = 0.0
        for stage in ("tune", "gait", "linearize", "floquet", "synth"):
            art = load(Path(out) / f"{stage}.h5")
            total += art.attrs["wall_time_s"]
            print(f"  {stage:10s} {art.attrs['wall_time_s']:6.2f}")
        print(f"  {'all':10s} {total:6.2f}")
        syn = load(Path(out) / "synth.h5")
        for norm in ("h2", "hinf"):
            print(f"    {norm} LMI solve {syn.group(norm).attrs['solve_time_s']:6.2f}")
        print(f"  whole `robustgait run --force` (process, plots, imports): {wall:.1f} s")
        if record is not None:
            from robustgait.validation.facts import facts_record
            from robustgait.validation.results import write_record

            stages = [Path(out) / f"{s}.h5" for s in ("tune", "gait", "linearize", "floquet",
                                                      "synth")]  # fmt: skip
            rec = facts_record(stages, "every stage, cold", "python bench/run.py --record DIR")
            rec["facts"]["bench.run_wall_s"] = wall
            rec["facts"]["bench.stages_wall_s"] = total
            write_record(rec, record)


if __name__ == "__main__":
    import argparse

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--record", type=Path, default=None, help="write the stage times and the "
                        "loop's figures as fact records into this folder")
    parser.add_argument("--only", default="", help="comma-separated: mpc, stages, tune, wbc, a1, "
                        "campaign, rmpc (default: all)")
    args = parser.parse_args()
    only = set(filter(None, args.only.split(",")))

    def wanted(name: str) -> bool:
        return not only or name in only

    print(
        f"python {sys.version.split()[0]}, cores {os.cpu_count()}, "
        f"OPENBLAS_CORETYPE={os.environ.get('OPENBLAS_CORETYPE', 'unset')}"
    )
    if wanted("mpc"):
        bench_mpc()
    if wanted("stages"):
        bench_pipeline(args.record / "speed_stages.json" if args.record else None)
    for script in ("bench_tune.py", "bench_wbc.py", "bench_a1.py", "bench_campaign.py",
                   "bench_rmpc.py"):  # fmt: skip
        if not wanted(script.removeprefix("bench_").removesuffix(".py")):
            continue
        print()
        extra = []
        if args.record is not None and script == "bench_a1.py":
            extra = ["--record", str(args.record / "speed_loop.json")]
        subprocess.run([sys.executable, str(ROOT / "bench" / script), *extra], check=False)
