"""The learning curves of every trained vertex network of an artifact folder on one figure.

    .venv/bin/python studies/rmpc_curves.py artifacts/paper_trot_0p5

Reads ``rmpc<p>-seed<s>.h5`` (their ``curve_*`` datasets and ``budget_json``), prints the budget
of each training and the mean return and failed fraction of its first and last 20 episodes, and
writes ``rmpc-curves.png`` in the folder.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import h5py
import numpy as np

from robustgait.learning.train import Curve
from robustgait.plots.rmpc import WINDOW, learning_curves_png


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("folder", type=Path)
    args = parser.parse_args()
    curves = {}
    for path in sorted(args.folder.glob("rmpc*-seed*.h5")):
        with h5py.File(path) as h:
            c = Curve(
                steps=h["curve_steps"][()].tolist(),
                returns=h["curve_returns"][()].tolist(),
                lengths_s=h["curve_lengths_s"][()].tolist(),
                failed=h["curve_failed"][()].tolist(),
            )
            budget = json.loads(h.attrs["budget_json"])
        label = path.stem.replace("-seed", " seed ")
        curves[label] = c
        ret, fail = np.asarray(c.returns), np.asarray(c.failed, dtype=float)
        print(f"{label}: {budget['timesteps']} steps, {budget['simulated_s']:.0f} simulated s,"
              f" {budget['wall_s'] / 60:.1f} min wall, {budget['workers']} worker(s),"
              f" {budget['episodes']} episodes; return {ret[:WINDOW].mean():.0f} -> "
              f"{ret[-WINDOW:].mean():.0f}, failed {fail[:WINDOW].mean():.2f} -> "
              f"{fail[-WINDOW:].mean():.2f} (first -> last {WINDOW} episodes)")  # fmt: skip
    out = learning_curves_png(curves, args.folder / "rmpc-curves.png")
    print(f"wrote {out}" if out else "no weights artifacts found")


if __name__ == "__main__":
    main()
