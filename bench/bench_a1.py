"""Benchmark of the full-order validation loop (paper §V: MPC at 160 Hz, WBC at 1 kHz).

Runs one A1 trial of a scenario (default: ``flat`` for 10 s) with the normal MPC and prints
the real-time factor (simulated / wall time, one process), the MPC and WBC timing (median,
p99, max per call), the count of 1 ms deadline misses (ticks whose MPC + targets + WBC took
longer than a WBC period), and the force transmission (trap 20). ``--profile`` adds the top
functions by own time (cProfile inflates Python-heavy code; read ratios, not absolutes).

The normal law needs only the template's orbit, computed here (a few seconds) unless
``--out DIR`` names an artifact folder with ``gait.h5``. The machine is shared and noisy:
read medians from one run. Usage::

    .venv/bin/python bench/bench_a1.py [--seconds 10] [--scenario flat] [--profile]
"""

from __future__ import annotations

import argparse
import cProfile
import os
import platform
import pstats
import time
from pathlib import Path

import mujoco
import numpy as np

from robustgait.control.robust_law import RobustLaw
from robustgait.spec import load_spec
from robustgait.validation.a1 import run_a1_trial

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "gaits" / "trot_0p5.toml"
TARGET_RTF = 5.0  # brief: >= 2x real time, target >= 5x


def normal_law(spec, out_dir: Path | None) -> RobustLaw:
    if out_dir is not None:
        from robustgait.validation.laws import load_laws

        return load_laws(spec, out_dir, ("normal",))[0]["normal"]
    from robustgait.analysis.orbit import find_orbit
    from robustgait.sim.template import TemplateLoop

    loop = TemplateLoop(spec)
    return RobustLaw.zero(find_orbit(loop).Z, loop.sched.contact_table())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--spec", type=Path, default=SPEC)
    parser.add_argument("--scenario", default="flat")
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--out", type=Path, default=None, help="artifact folder with gait.h5")
    parser.add_argument("--profile", action="store_true", help="print the cProfile top 25")
    args = parser.parse_args()
    spec = load_spec(args.spec)
    host = f"{platform.machine()}, {os.cpu_count()} cpus"
    print(f"mujoco {mujoco.__version__}, numpy {np.__version__}, {host}")
    t0 = time.perf_counter()
    law = normal_law(spec, args.out)
    print(f"orbit / law ready in {time.perf_counter() - t0:.1f} s")
    scenario = spec.scenario(args.scenario)
    prof = cProfile.Profile() if args.profile else None
    if prof is not None:
        prof.enable()
    log = run_a1_trial(spec, scenario, law, duration_s=args.seconds)
    if prof is not None:
        prof.disable()
    a = log.attrs
    print(
        f"{args.scenario}, {a['simulated_s']:.1f} s simulated, survived {a['survived']}, "
        f"mean forward speed {a['mean_forward_speed_mps']:.4f} m/s"
    )
    note = "" if args.profile else f" (target >= {TARGET_RTF:.0f}x)"
    print(f"real-time factor {a['real_time_factor']:.2f}x{note}, wall {a['wall_time_s']:.2f} s")
    for what in ("mpc", "wbc", "tick"):
        print(
            f"  {what:4s} per call: median {a[f'{what}_time_median_ms'] * 1e3:7.1f} us   "
            f"p99 {a[f'{what}_time_p99_ms'] * 1e3:7.1f} us   "
            f"max {a[f'{what}_time_max_ms'] * 1e3:8.1f} us"
        )
    print(
        f"  MPC calls {a['mpc_calls']}, WBC steps {a['wbc_steps']}, fallbacks "
        f"{a['wbc_fallbacks']}, 1 ms deadline misses {a['deadline_misses_1ms']}"
    )

    def fmt(key: str) -> str:
        return np.array2string(np.asarray(a[key]), precision=2)

    print(
        f"force transmission (x, y, z): raw {fmt('force_transmission')}, detrended "
        f"{fmt('force_transmission_detrended')}, probe f_des "
        f"{fmt('force_transmission_probe_fdes')}, probe plan {fmt('force_transmission_probe_plan')}"
    )
    print(f"|f_wbc - f_des| RMS (x, y, z) {fmt('f_des_gap_rms_xyz_N')} N")
    if prof is not None:
        pstats.Stats(prof).sort_stats("tottime").print_stats(25)


if __name__ == "__main__":
    main()
