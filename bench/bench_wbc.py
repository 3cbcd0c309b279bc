"""Benchmark of the whole-body controller (eq. 31–33) on the project's A1.

Runs a 2 s standing simulation per QP backend (all four feet in stance, targets = the initial
pose, f_des = m g / 4; ``daqp`` with and without the certified KKT fast path) and prints the
median and 99th percentile, in µs, of

* ``build``: assembling the QP (kinematics, Jacobians, J̇q̇, D⁻¹ solves, dense matrices),
* ``solve``: the QP solve,
* ``build+solve``: one WBC step as the controller sees it,
* ``mj_step``: ``mj_step1`` + ``mj_step2`` (physics only).

No assertions: the figures are for the reader. Usage::

    .venv/bin/python bench/bench_wbc.py [--seconds 2.0] [--backends daqp piqp]
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import mujoco
import numpy as np

from robustgait.control.wbc import BACKENDS, WholeBodyController
from robustgait.sim.a1 import load_model


def _stats_us(samples: list[float]) -> str:
    a = np.asarray(samples) * 1e6
    return f"median {np.median(a):8.1f}   p99 {np.percentile(a, 99):8.1f}   max {a.max():8.1f}"


def run(backend: str, seconds: float, fast: bool = True) -> dict[str, list[float]]:
    """One standing run; returns per-step wall times in seconds."""
    model = load_model()
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    mujoco.mj_forward(model, data)
    wbc = WholeBodyController(model, backend=backend)
    wbc.kkt_fast_path = fast and backend == "daqp"
    targets = wbc.hold_targets(data)
    times: dict[str, list[float]] = {"build": [], "solve": [], "build+solve": [], "mj_step": []}
    z0 = targets.base_pos[2]
    worst_dz = 0.0
    for _ in range(round(seconds / model.opt.timestep)):
        t0 = time.perf_counter()
        mujoco.mj_step1(model, data)
        t1 = time.perf_counter()
        out = wbc.step(data, targets)
        data.ctrl[:] = out.tau
        t2 = time.perf_counter()
        mujoco.mj_step2(model, data)
        t3 = time.perf_counter()
        times["build"].append(out.build_time_s)
        times["solve"].append(out.solve_time_s)
        times["build+solve"].append(t2 - t1)
        times["mj_step"].append((t1 - t0) + (t3 - t2))
        worst_dz = max(worst_dz, abs(wbc.base_position(data)[2] - z0))
    print(
        f"[{backend}{' + KKT fast path' if wbc.kkt_fast_path else ''}] {len(times['solve'])} "
        f"steps, failures {wbc.n_failures}, fast path {wbc.n_fast}, "
        f"max |COM height error| {worst_dz * 1e3:.2f} mm"
    )
    return times


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=2.0)
    parser.add_argument("--backends", nargs="+", default=list(BACKENDS), choices=BACKENDS)
    args = parser.parse_args()
    host = f"{platform.machine()}, {os.cpu_count()} cpus"
    print(f"mujoco {mujoco.__version__}, numpy {np.__version__}, {host}")
    runs = [(b, True) for b in args.backends] + [("daqp", False)] * ("daqp" in args.backends)
    for backend, fast in runs:
        times = run(backend, args.seconds, fast)
        for key, samples in times.items():
            print(f"  {key:12s} {_stats_us(samples)}  µs")


if __name__ == "__main__":
    main()
