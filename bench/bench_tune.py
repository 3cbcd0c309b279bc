"""The tune stage as a fresh clone runs it: `robustgait tune` on the default gait with numba's
cache empty (every kernel compiled) and, after it, warm, as whole processes; the stage's own
wall time is read from tune.h5. With ``--against REF`` the same is run for the code at git
REF (checked out in a temporary worktree), alternating A B A B, and the two searches are
compared evaluation by evaluation: the design asked for, feasibility, and the certified H2.

Target: the stage <= 15 s cold on the 2-core machine, choosing the same design
(each weight within 1 %, the norm within 0.1 %) as the search it replaces.

    .venv/bin/python bench/bench_tune.py [--runs 3] [--against b3122b6]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import h5py
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "gaits" / "trot_0p5.toml"
WEIGHTS = ("q_r", "q_v", "q_att", "q_w", "raibert_gain_s", "friction_mu")


def run_tune(code: Path, out: Path, numba_dir: Path) -> float:
    """One `robustgait tune` of the code at ``code``; returns the process's wall time."""
    env = {**os.environ, "PYTHONPATH": str(code), "NUMBA_CACHE_DIR": str(numba_dir)}
    t0 = time.perf_counter()
    subprocess.run(
        [sys.executable, "-m", "robustgait", "tune", str(SPEC), "--out", str(out)],
        check=True, capture_output=True, env=env, cwd=code,
    )  # fmt: skip
    return time.perf_counter() - t0


def summary(path: Path) -> dict:
    with h5py.File(path) as h:
        ev = h["evaluations"]
        return {
            "stage_s": float(h.attrs["wall_time_s"]),
            "chosen": {n: float(h.attrs[f"chosen_{n}"]) for n in WEIGHTS},
            "reference": str(h.attrs["chosen_position_reference"]),
            "h2": float(h.attrs["chosen_h2"]),
            "designs": np.stack([ev[n][()] for n in WEIGHTS], axis=1),
            "feasible": ev["feasible"][()],
            "all_h2": ev["h2"][()],
        }


def measure(code: Path, tmp: Path, tag: str, i: int) -> dict:
    numba_dir = tmp / f"numba-{tag}-{i}"
    cold = run_tune(code, tmp / f"{tag}-cold-{i}", numba_dir)
    warm = run_tune(code, tmp / f"{tag}-warm-{i}", numba_dir)
    s = summary(tmp / f"{tag}-cold-{i}" / "tune.h5")
    warm_stage = summary(tmp / f"{tag}-warm-{i}" / "tune.h5")["stage_s"]
    s.update(cold=cold, warm=warm, warm_stage_s=warm_stage)
    return s


def report(tag: str, runs: list[dict]) -> None:
    def med(key: str) -> str:
        v = np.array([r[key] for r in runs])
        return f"{np.median(v):5.1f} ({v.min():.1f}-{v.max():.1f})"

    print(f"  {tag:8s} process cold {med('cold')}, warm {med('warm')}; stage cold "
          f"{med('stage_s')}, warm {med('warm_stage_s')}")  # fmt: skip
    r = runs[0]
    print(f"           chose {r['reference']}, H2 {r['h2']:.7f}, "
          + ", ".join(f"{n} {v:.6g}" for n, v in r["chosen"].items()))


def compare(a: dict, b: dict) -> None:
    w = max(abs(a["chosen"][n] - b["chosen"][n]) / abs(b["chosen"][n]) for n in WEIGHTS)
    same = a["designs"].shape == b["designs"].shape and np.array_equal(a["designs"], b["designs"])
    dh = abs(a["h2"] - b["h2"]) / b["h2"]
    print(f"  chosen weights' largest relative difference {w:.2e}, H2 {dh:.2e}, same reference "
          f"{a['reference'] == b['reference']}")
    if same:
        fin = np.isfinite(a["all_h2"]) & np.isfinite(b["all_h2"])
        rel = np.abs(a["all_h2"][fin] - b["all_h2"][fin]) / b["all_h2"][fin]
        print(f"  every one of the {len(a['designs'])} evaluations asked for the same design; "
              f"feasibility equal {np.array_equal(a['feasible'], b['feasible'])}, H2 largest "
              f"relative difference {rel.max():.1e}")  # fmt: skip
    else:
        print("  the two searches asked for different designs")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--against", help="a git ref whose tune stage runs beside this one")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as t:
        tmp = Path(t)
        codes = {"this": ROOT}
        if args.against:
            other = tmp / "against"
            subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(other),
                            args.against], check=True, capture_output=True)  # fmt: skip
            codes[args.against] = other
        try:
            runs: dict[str, list[dict]] = {tag: [] for tag in codes}
            for i in range(args.runs):
                for tag, code in codes.items():
                    runs[tag].append(measure(code, tmp, tag.replace("/", "_"), i))
            print(f"tune stage on {SPEC.name}, {args.runs} runs each (s; median (min-max)); cold = "
                  "numba's cache empty")  # fmt: skip
            for tag, rs in runs.items():
                report(tag, rs)
            if args.against:
                a, b = runs["this"], runs[args.against]
                ratio = np.array([x["cold"] / y["cold"] for x, y in zip(a, b, strict=True)])
                print(f"  paired ratio this/{args.against}, cold process: median "
                      f"{np.median(ratio):.2f} ({ratio.min():.2f}-{ratio.max():.2f})")
                compare(a[0], b[0])
        finally:
            if args.against:
                cmd = ["git", "-C", str(ROOT), "worktree", "remove", "--force", str(other)]
                subprocess.run(cmd, check=False, capture_output=True)


if __name__ == "__main__":
    main()
