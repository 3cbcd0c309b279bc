"""Benchmark of the RL-based robust MPC's solve time against the normal MPC (Fig. 10's
comparison reports 4.2 ms for two vertices and 10.9 ms for three, on an i7-1185G7).

Runs one A1 trial per controller on the same calibrated block terrain (seed 0, 6.25 cm,
``--seconds`` long, default 10 s) with the trained networks of ``--out`` (the weights of
``rmpc.seed``), and prints per MPC sample, as medians and p99 in ms:

* the QP: build + solve (``mpc_time_*_ms``; for the RMPC the combined multi-stage QP);
* the whole sample: the QP plus the network's inference, the footholds and the loop's
  bookkeeping (``mpc_sample_time_median_us``);

and the ratio of each median to the normal MPC's. Without trained weights in ``--out`` (or
with ``--random``) it uses networks of random weights at the scale of a trained one (the
vertices then hit their bounds often, so the QP is at its hardest), and says so. It runs the
pipeline on the spec first when its artifacts are missing.

The machine is shared and noisy: read medians and ratios from one run. Usage::

    .venv/bin/python bench/bench_rmpc.py [--out artifacts/paper_trot_0p5] [--seconds 10]
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from robustgait.artifacts import ArtifactError
from robustgait.pipeline import load_laws
from robustgait.spec import load_spec
from robustgait.validation.a1 import run_a1_trial

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "gaits" / "paper" / "trot_0p5.toml"
PAPER_MS = {"rmpc2": 4.2, "rmpc3": 10.9}


def random_network(net, scale: float = 0.08):
    rng = np.random.default_rng(0)
    W = tuple(w + scale * rng.standard_normal(w.shape) for w in net.weights)
    b = tuple(v + scale * rng.standard_normal(v.shape) for v in net.biases)
    return dataclasses.replace(net, weights=W, biases=b)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--spec", type=Path, default=SPEC)
    parser.add_argument("--out", type=Path, default=None, help="artifact folder")
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--random", action="store_true", help="random weights (see above)")
    args = parser.parse_args()
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    spec = load_spec(args.spec)
    out = args.out or ROOT / "artifacts" / spec.name
    try:
        laws = load_laws(spec, out, ("normal",))[0]
    except ArtifactError:
        subprocess.run([sys.executable, "-m", "robustgait", "run", str(args.spec), "--out",
                        str(out)], check=True, stdout=subprocess.DEVNULL)  # fmt: skip
        laws = load_laws(spec, out, ("normal",))[0]
    if not args.random:
        try:
            laws.update(load_laws(spec, out, ("rmpc2", "rmpc3"))[0])
        except ArtifactError as exc:
            print(f"no trained weights ({exc}); random weights instead")
            args.random = True
    if args.random:
        zero = laws["normal"]
        from robustgait.control.vertex_policy import VertexNetwork

        r = spec.rmpc
        for name, p in (("rmpc2", 2), ("rmpc3", 3)):
            net = VertexNetwork.zero(p, r.d_max, r.obs_scale, zero.Z_star[:, :12])
            laws[name] = dataclasses.replace(zero, name=name, rmpc=random_network(net))
    sc = spec.scenario("terrain").model_copy(
        update={"terrain_block_height_m": 0.0625, "seed": 0, "duration_s": args.seconds}
    )
    print(f"A1, block terrain 6.25 cm (seed 0), {args.seconds:g} s per controller;"
          f" weights: {'random' if args.random else out}")  # fmt: skip
    print(f"{'controller':<10} {'QP median':>10} {'QP p99':>8} {'sample median':>14}"
          f" {'ratio':>6} {'paper':>7}  survived")  # fmt: skip
    base = None
    for name, law in laws.items():
        a = run_a1_trial(spec, sc, law, duration_s=args.seconds).attrs
        qp, p99 = a["mpc_time_median_ms"], a["mpc_time_p99_ms"]
        sample = a.get("mpc_sample_time_median_us", float("nan")) / 1e3
        base = qp if base is None else base
        paper = f"{PAPER_MS[name]:.1f} ms" if name in PAPER_MS else ""
        print(f"{name:<10} {qp:>8.3f}ms {p99:>6.3f}ms {sample:>12.3f}ms {qp / base:>6.1f}"
              f" {paper:>7}  {bool(a['survived'])} ({a.get('failure_reason', '')})")  # fmt: skip


if __name__ == "__main__":
    main()
