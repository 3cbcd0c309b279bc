"""Benchmark of the full-order validation loop (paper §V: MPC at 160 Hz, WBC at 1 kHz).

Runs one A1 trial of a scenario (default: ``flat`` for 10 s) with the normal MPC and the
logging a campaign needs (``a1.diagnostics`` off unless ``--diagnostics``), then, in the same
process, the yardsticks on the same model and states:

* a bare ``mj_step`` loop from states recorded at every MPC sample of the same run (control
  held); every cost is printed as µs per simulated ms and as a ratio to that bare step;
* a plain ``daqp.solve`` on the same MPC and WBC QP matrices, against which the MPC's build +
  solve and the WBC's build + solve medians are given as ratios.

On a shared machine the wall time includes the time the process waits for a core; the CPU
time of the loop's thread (``time.thread_time``, which leaves out OpenBLAS's helper threads)
is printed beside it. The bare step is the median
of single steps, so it is close to an unshared core's figure.

The machine is shared and noisy: read medians and ratios from one run. ``--profile`` adds the
cProfile top 25 (it inflates Python-heavy code). Usage::

    .venv/bin/python bench/bench_a1.py [--seconds 10] [--scenario flat] [--diagnostics]
"""

from __future__ import annotations

import argparse
import cProfile
import os
import platform
import pstats
import time
from pathlib import Path

import daqp
import mujoco
import numpy as np

from robustgait.assemble import layered_config, layered_loop
from robustgait.control.robust_law import RobustLaw
from robustgait.sim.timing import COMPONENTS, bare_step_times_s
from robustgait.spec import load_spec
from robustgait.validation.a1 import build_scene, run_a1_trial
from robustgait.validation.facts import write_measured

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "gaits" / "trot_0p5.toml"
TARGET_RATIO = 12.0  # loop <= 12x a bare mj_step (>= 6x real time); target 7x
TARGET_QP_US = 50.0  # MPC QP build + solve and WBC build + solve medians


def normal_law(spec, out_dir: Path | None) -> RobustLaw:
    if out_dir is not None:
        from robustgait.pipeline import load_laws

        return load_laws(spec, out_dir, ("normal",))[0]["normal"]
    from robustgait.analysis.orbit import find_orbit
    from robustgait.assemble import orbit_settings, template_loop

    loop = template_loop(spec)
    return RobustLaw.zero(find_orbit(loop, orbit_settings(spec)).Z, loop.sched.contact_table())


def record(spec, law, scenario, config, seconds: float):
    """States, controls, MPC inputs and WBC QPs of the same (deterministic) run, per sample."""
    from robustgait.assemble import disturbance

    model = build_scene(scenario)
    loop = layered_loop(spec, law, model, disturbance(scenario, None), config)
    kind = mujoco.mjtState.mjSTATE_FULLPHYSICS
    states, ctrls, mpc_in, wbc_qp = [], [], [], []
    for _ in range(round(seconds / loop.h)):
        loop.tick_begin()
        if loop.mpc_ran:
            mpc_in.append((loop.k - 1, loop.x.copy(), loop.z[12:16].reshape(2, 2).copy()))
        loop.tick_end()
        if loop.mpc_ran:
            state = np.empty(mujoco.mj_stateSize(model, kind))
            mujoco.mj_getState(model, loop.data, state, kind)
            states.append(state)
            ctrls.append(loop.data.ctrl.copy())
            wbc_qp.append(loop.wbc.qp_arrays(loop.contact))
    return model, loop, np.array(states), np.array(ctrls), mpc_in, wbc_qp


def plain_daqp_us(problems) -> np.ndarray:
    """Wall time (µs) of one cold ``daqp.solve`` per problem (H, g, A, bupper, blower, sense)."""
    out = []
    for H, g, A, bu, bl, sense in problems:
        t0 = time.perf_counter()
        daqp.solve(H, g, A, bu, bl, sense)
        out.append(time.perf_counter() - t0)
    return np.array(out) * 1e6


def mpc_problems(loop, mpc_in):
    """The MPC's QPs at the recorded samples, in daqp's form, and its build + solve times."""
    mpc, probs, times = loop.mpc, [], []
    for k, x, st in mpc_in:
        t0 = time.perf_counter()
        mpc.solve(k, x, st)
        times.append(time.perf_counter() - t0)
        d = mpc.build(k, x, st)
        bu = np.concatenate([mpc.ub, mpc.h])
        bl = np.concatenate([mpc.lb, np.full(mpc.h.size, -1e30)])
        probs.append((d.H, d.g, mpc.G, bu, bl, np.zeros(bu.size, dtype=np.int32)))
    return probs, np.array(times) * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--spec", type=Path, default=SPEC)
    parser.add_argument("--scenario", default="flat")
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--state-seconds", type=float, default=2.0, help="states for yardsticks")
    parser.add_argument("--diagnostics", action="store_true", help="per-tick diagnostics on")
    parser.add_argument("--out", type=Path, default=None, help="artifact folder with gait.h5")
    parser.add_argument("--profile", action="store_true", help="print the cProfile top 25")
    parser.add_argument("--record", type=Path, default=None, help="write the figures as a "
                        "fact record (docs/results/records/*.json)")
    args = parser.parse_args()
    diag = "true" if args.diagnostics else "false"
    spec = load_spec(args.spec, overrides=[f"a1.diagnostics={diag}"])
    host = f"{platform.machine()}, {os.cpu_count()} cpus"
    blas = os.environ.get("OPENBLAS_CORETYPE", "unset")
    print(f"mujoco {mujoco.__version__}, numpy {np.__version__}, {host}, OPENBLAS_CORETYPE={blas}")
    law = normal_law(spec, args.out)
    scenario = spec.scenario(args.scenario)
    prof = cProfile.Profile() if args.profile else None
    if prof is not None:
        prof.enable()
    try:  # load the compiled WBC kernels outside the timed run (after the speed work)
        from robustgait.control.wbc.kernels import warm_up

        warm_up()
    except ImportError:
        pass
    cpu0 = time.thread_time()
    log = run_a1_trial(spec, scenario, law, duration_s=args.seconds)
    cpu_s = time.thread_time() - cpu0
    if prof is not None:
        prof.disable()
    config = layered_config(spec)
    model, loop, states, ctrls, mpc_in, wbc_qp = record(
        spec, law, scenario, config, args.state_seconds
    )
    bare_us = float(np.median(bare_step_times_s(model, states, ctrls))) * 1e6
    a = log.attrs
    sim_ms = a["simulated_s"] * 1e3
    wall_us = a["wall_time_s"] * 1e6 / sim_ms
    print(
        f"{args.scenario}, {a['simulated_s']:.1f} s simulated, survived {a['survived']}, "
        f"mean forward speed {a['mean_forward_speed_mps']:.4f} m/s, diagnostics "
        f"{'on' if args.diagnostics else 'off'}"
    )
    print(f"bare mj_step (same model, {len(states)} recorded states): median {bare_us:.1f} us")
    print(f"  {'component':16s} {'us / sim ms':>11s} {'x bare step':>11s}")
    named = 0.0
    for name in COMPONENTS:
        us = a[f"time_us_per_ms_{name}"]
        named += us
        print(f"  {name:16s} {us:11.1f} {us / bare_us:11.2f}")
    other = wall_us - named
    print(f"  {'(unaccounted)':16s} {other:11.1f} {other / bare_us:11.2f}")
    print(
        f"  {'whole loop':16s} {wall_us:11.1f} {wall_us / bare_us:11.2f}   (target <= 7x, "
        f"done <= {TARGET_RATIO:.0f}x)"
    )
    cpu_us = cpu_s * 1e6 / sim_ms
    print(
        f"real-time factor {a['real_time_factor']:.2f}x (wall {a['wall_time_s']:.2f} s); "
        f"CPU time of the loop's thread {cpu_us:.1f} us / sim ms = {cpu_us / bare_us:.2f}x bare "
        f"step, "
        f"{1e3 / cpu_us:.2f}x real time on a core of its own"
    )
    mpc_probs, mpc_us = mpc_problems(loop, mpc_in)
    mpc_plain = plain_daqp_us(mpc_probs)
    wbc_plain = plain_daqp_us([p for p in wbc_qp if p is not None])
    med = np.median
    print("QP medians (us)      in loop   re-run   plain daqp   ratio")
    print(
        f"  MPC build + solve  {a['mpc_qp_time_median_us']:8.1f} {med(mpc_us):8.1f} "
        f"{med(mpc_plain):12.1f} {a['mpc_qp_time_median_us'] / med(mpc_plain):7.2f}"
    )
    print(
        f"  WBC build + solve  {a['wbc_build_solve_time_median_us']:8.1f} {'':8s} "
        f"{med(wbc_plain):12.1f} {a['wbc_build_solve_time_median_us'] / med(wbc_plain):7.2f}"
    )
    print(
        f"  (targets <= {TARGET_QP_US:.0f} us each; MPC sample in the loop, all of it: "
        f"{a['mpc_sample_time_median_us']:.1f} us)"
    )
    print(
        f"  MPC calls {a['mpc_calls']}, WBC steps {a['wbc_steps']}, fallbacks "
        f"{a['wbc_fallbacks']}, 1 ms deadline misses {a['deadline_misses_1ms']}"
    )
    if prof is not None:
        pstats.Stats(prof).sort_stats("tottime").print_stats(25)
    if args.record is not None:
        figures = {f"{name}_us_per_ms": a[f"time_us_per_ms_{name}"] for name in COMPONENTS}
        figures |= {
            "bare_step_us": bare_us, "whole_loop_us_per_ms": wall_us,
            "whole_loop_x_bare_step": wall_us / bare_us, "unaccounted_us_per_ms": other,
            "real_time_factor": float(a["real_time_factor"]), "thread_cpu_us_per_ms": cpu_us,
            "mpc_build_solve_median_us": float(a["mpc_qp_time_median_us"]),
            "mpc_sample_median_us": float(a["mpc_sample_time_median_us"]),
            "wbc_build_solve_median_us": float(a["wbc_build_solve_time_median_us"]),
            "mpc_plain_daqp_median_us": float(med(mpc_plain)),
            "wbc_plain_daqp_median_us": float(med(wbc_plain)),
            "deadline_misses_1ms": int(a["deadline_misses_1ms"]),
            "wbc_steps": int(a["wbc_steps"]), "simulated_s": float(a["simulated_s"]),
        }  # fmt: skip
        write_measured(args.record, "the full-order loop", {"bench_a1." + k: v
                           for k, v in figures.items()})  # fmt: skip


if __name__ == "__main__":
    main()
