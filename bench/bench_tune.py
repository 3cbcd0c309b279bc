"""The tune stage's cost: one evaluation (orbit, exact Jacobians, input Jacobians, certified
periodic H2 norm) of the paper's design, with the compiled SRB step against the numpy RK4 it
replaced (``tests/reference/srb.py``), in alternating pairs so both see the same machine.
Target: the whole stage (60 evaluations per reference, two references on two processes)
within 2 minutes on the 2-core machine.

    .venv/bin/python bench/bench_tune.py [--pairs 5]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
SPEC = ROOT / "gaits" / "paper" / "trot_0p5.toml"


def main() -> None:
    from robustgait.assemble import design_of
    from robustgait.sim import template
    from robustgait.spec import load_spec
    from robustgait.stages.tune import _NoCache, evaluator
    from tests.reference.srb import srb_step_numpy

    ap = argparse.ArgumentParser()
    ap.add_argument("--pairs", type=int, default=5)
    a = ap.parse_args()
    spec = load_spec(SPEC)
    ev = evaluator(spec, _NoCache())
    d = design_of(spec)
    ev(d)  # compile the kernels
    compiled = template.srb_step
    times: dict[str, list[float]] = {"kernel": [], "numpy": []}
    norms = set()
    for _ in range(a.pairs):
        for name, step in (("kernel", compiled), ("numpy", srb_step_numpy)):
            template.srb_step = step
            t0 = time.perf_counter()
            e = ev(d)
            times[name].append(time.perf_counter() - t0)
            norms.add(round(e.h2, 12))
    template.srb_step = compiled
    k, n = np.array(times["kernel"]), np.array(times["numpy"])
    print(f"one tune evaluation, {a.pairs} alternating pairs (s): kernel median {np.median(k):.2f} "
          f"({k.min():.2f}-{k.max():.2f}), numpy median {np.median(n):.2f} "
          f"({n.min():.2f}-{n.max():.2f}); paired ratio numpy/kernel median "
          f"{np.median(n / k):.2f}")  # fmt: skip
    print(f"the same norm from both: {len(norms) == 1} ({sorted(norms)})")


if __name__ == "__main__":
    main()
