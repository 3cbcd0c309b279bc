"""Does the tune stage's norm predict survival? For a set of nominal MPC designs: the certified
H2 norm (``robustgait tune``, no search) against paired campaign success on the template and
on the A1, with Spearman's rank correlation and a bootstrap interval over the designs' seeds.

    .venv/bin/python studies/norm_vs_survival.py [--a1-trials 40] [--srb-trials 50] [--out DIR]

Each design is the paper's spec (gaits/paper/trot_0p5.toml) with ``--set`` overrides; every
campaign is resumable (rerun the command after an interruption). Writes
``DIR/norm_vs_survival.json`` and ``DIR/norm_vs_survival.png``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "gaits" / "paper" / "trot_0p5.toml"
RG = [sys.executable, "-m", "robustgait"]


def q(qr: float, qv: float, qatt: float, qw: float) -> str:
    """The override of mpc.Q_diag with these weights (z and vz keep the paper's)."""
    Q = [qr, qr, 3e6, qv, qv, 1e4, qatt, qatt, qatt, qw, qw, qw]
    return "mpc.Q_diag=[" + ",".join(f"{v:g}" for v in Q) + "]"


TUNED = ["mpc.friction_mu=0.7"]


#: name -> overrides of the paper's spec. The paper's design, the tune stage's choices at two
#: budgets, the re-anchored and absolute velocity-weight designs measured by hand, and points
#: around them.
DESIGNS: dict[str, list[str]] = {
    "paper": [],
    "paper_qv1e5": [q(3e5, 1e5, 1e5, 5e3)],
    "paper_qv1e3": [q(3e5, 1e3, 1e5, 5e3)],
    "paper_qatt1e6": [q(3e5, 1e4, 1e6, 5e3)],
    "reanchored_qv1e5": [q(3e5, 1e5, 1e5, 5e3), "mpc.position_reference=reanchored"],
    "tuned_24": [q(1.09e6, 6e4, 5.19e5, 119), "gait.raibert_gain_s=0.034", *TUNED],
    "tuned_mid": [q(4.21e6, 3.99e5, 1.64e6, 116), "gait.raibert_gain_s=0.033", *TUNED],
    "tuned_64": [q(3.33e6, 5.16e5, 2.81e6, 217), "gait.raibert_gain_s=0.0", *TUNED],
    # chosen by the tune stage once the output had its force rows (measured after the fit)
    "tuned": [q(4.18e5, 3.43e4, 1.92e5, 395), "gait.raibert_gain_s=0.0745", *TUNED],
    # chosen with k_v held at 0.03 s (tune.fixed, docs/design.md trap 38): the shipped design
    "tuned_kv_fixed": [q(4.182e5, 4.346e4, 2.61e5, 780.2), *TUNED],
}
#: Designs measured before the output had force rows (the fit of the force budgets); the
#: others are out of sample.
FIT = ("paper", "paper_qv1e5", "paper_qv1e3", "paper_qatt1e6", "reanchored_qv1e5", "tuned_24",
       "tuned_mid", "tuned_64")  # fmt: skip


def run(args: list[str]) -> None:
    r = subprocess.run([*RG, *args], cwd=ROOT, capture_output=True, text=True)
    if r.returncode != 0:
        raise SystemExit(f"{' '.join(args[:2])}: {r.stderr.strip().splitlines()[-1]}")


def sets(over: list[str]) -> list[str]:
    return [a for o in over for a in ("--set", o)]


def successes(path: Path) -> np.ndarray:
    with h5py.File(path) as h:
        return np.asarray(h["normal/survived"][()], dtype=bool)


def spearman(x: np.ndarray, y: np.ndarray) -> float:
    from scipy.stats import spearmanr

    return float(spearmanr(x, y).statistic)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--a1-trials", type=int, default=40)
    ap.add_argument("--srb-trials", type=int, default=50)
    ap.add_argument("--a1-force", type=float, default=50.0)
    ap.add_argument("--seed", type=int, default=7000)
    ap.add_argument("--out", type=Path, default=ROOT / "artifacts" / "norm_vs_survival")
    ap.add_argument("--only", nargs="*", default=None)
    ap.add_argument("--collect-only", action="store_true", help="read the artifacts, run nothing")
    a = ap.parse_args()
    rows = {}
    for name, over in DESIGNS.items():
        if a.only and name not in a.only:
            continue
        out = a.out / name
        s = sets(over)
        run(["tune", str(SPEC), "--out", str(out), *s])  # the norm, always recomputed
        if not a.collect_only:
            run(["gait", str(SPEC), "--out", str(out), *s])
        with h5py.File(out / "tune.h5") as h:
            i = int(h.attrs["chosen_index"])
            ev = {k: float(h[f"evaluations/{k}"][i]) for k in ("h2", "velocity_sq", "attitude_sq",
                  "reach_sq", "force_sq", "speed_mps", "margin_N", "rho")}  # fmt: skip
        common = ["--controller", "normal", "--seed", str(a.seed)]
        force = ["--set", f"scenarios.random_force.max_N={a.a1_force:g}"]
        todo = [] if a.collect_only else [("a1", a.a1_trials, force), ("srb", a.srb_trials, [])]
        for plant, n, extra in todo:
            run(["validate", str(SPEC), "--out", str(out), "--plant", plant,
                 "--scenario", "random_force", "--trials", str(n),
                 *common, *s, *extra])  # fmt: skip
        a1 = successes(out / "validate" / "a1-random_force-trials.h5")
        srb = successes(out / "validate" / "srb-random_force-trials.h5")
        rows[name] = {**ev, "a1": a1.tolist(), "srb": srb.tolist()}
        print(f"{name:18s} H2 {ev['h2']:.3f}  a1 {a1.sum()}/{a1.size}  srb {srb.sum()}/{srb.size}",
              flush=True)  # fmt: skip
    if a.only and not a.collect_only:
        return
    names = list(rows)
    h2 = np.array([rows[n]["h2"] for n in names])
    result = {"designs": rows, "seed": a.seed, "a1_force_N": a.a1_force}
    rng = np.random.default_rng(0)
    for plant in ("a1", "srb"):
        S = np.array([rows[n][plant] for n in names], dtype=float)  # designs x seeds (paired)
        rho = spearman(-h2, S.mean(axis=1))
        boot = []
        for _ in range(2000):  # resample the paired seeds: the designs' rates move together
            idx = rng.integers(0, S.shape[1], S.shape[1])
            boot.append(spearman(-h2, S[:, idx].mean(axis=1)))
        boot = np.array(boot)
        boot = boot[np.isfinite(boot)]
        result[plant] = {"spearman": rho, "ci95": [float(np.quantile(boot, 0.025)),
                         float(np.quantile(boot, 0.975))]}  # fmt: skip
        print(f"{plant}: Spearman(-H2, success) {rho:.2f} [{result[plant]['ci95'][0]:.2f}, "
              f"{result[plant]['ci95'][1]:.2f}]")  # fmt: skip
    a.out.mkdir(parents=True, exist_ok=True)
    (a.out / "norm_vs_survival.json").write_text(json.dumps(result, indent=1))
    plot(rows, result, a.out / "norm_vs_survival.png")


def plot(rows: dict, result: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4.2), sharex=True)
    titles = ("A1 (MuJoCo)", "template (SRB)")
    for ax, plant, title in zip(axes, ("a1", "srb"), titles, strict=True):
        for name, r in rows.items():
            s = np.asarray(r[plant], dtype=float)
            n, k = s.size, s.sum()
            p = k / n
            z = 1.96
            c = (p + z * z / (2 * n)) / (1 + z * z / n)
            hw = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
            ax.errorbar(r["h2"], c, yerr=hw, fmt="o", capsize=3)
            ax.annotate(f"{name} {int(k)}/{n}", (r["h2"], p), fontsize=7,
                        xytext=(4, 4), textcoords="offset points")  # fmt: skip
        sp = result[plant]
        ax.set_title(f"{title}: Spearman {sp['spearman']:.2f} "
                     f"[{sp['ci95'][0]:.2f}, {sp['ci95'][1]:.2f}]", fontsize=9)  # fmt: skip
        ax.set_xlabel("tune norm: H2, w -> survival output (lower is better)")
        ax.set_ylabel("normal MPC success (Wilson 95 %)")
        ax.set_ylim(-0.05, 1.05)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
