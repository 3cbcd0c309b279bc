"""The tune stage's cost: one evaluation (orbit, exact Jacobians, input Jacobians, certified
periodic H2 norm) of the paper's design, with the compiled SRB step (what the stage uses)
against the numpy RK4 (``srb_step``, what the other stages use), in alternating pairs so both
see the same machine.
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
    from robustgait.model.srb import srb_step, srb_step_compiled
    from robustgait.sim import template
    from robustgait.spec import load_spec
    from robustgait.stages.tune import _NoCache, evaluator

    ap = argparse.ArgumentParser()
    ap.add_argument("--pairs", type=int, default=5)
    a = ap.parse_args()
    spec = load_spec(SPEC)
    ev = evaluator(spec, _NoCache())
    d = design_of(spec)
    ev(d)  # compile the kernels
    times: dict[str, list[float]] = {"kernel": [], "numpy": []}
    norms = set()
    init = template.TemplateLoop.__init__

    def with_plant(step):
        def patched(self, *args, **kwargs):
            init(self, *args, **kwargs)
            self._plant = step

        return patched

    for _ in range(a.pairs):
        for name, step in (("kernel", srb_step_compiled), ("numpy", srb_step)):
            template.TemplateLoop.__init__ = with_plant(step)
            t0 = time.perf_counter()
            e = ev(d)
            times[name].append(time.perf_counter() - t0)
            norms.add(round(e.h2, 9))
    template.TemplateLoop.__init__ = init
    k, n = np.array(times["kernel"]), np.array(times["numpy"])
    print(f"one tune evaluation, {a.pairs} alternating pairs (s): kernel median {np.median(k):.2f} "
          f"({k.min():.2f}-{k.max():.2f}), numpy median {np.median(n):.2f} "
          f"({n.min():.2f}-{n.max():.2f}); paired ratio numpy/kernel median "
          f"{np.median(n / k):.2f}")  # fmt: skip
    print(f"the same norm from both (to 1e-9): {len(norms) == 1} ({sorted(norms)})")


if __name__ == "__main__":
    main()
