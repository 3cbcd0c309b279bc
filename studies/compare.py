"""One paired success table from several campaign artifacts (the same seeds, different specs).

    .venv/bin/python studies/compare.py --baseline "paper normal" \\
        "paper normal=artifacts/paper_trot_0p5/validate/a1-random_force-trials.h5:normal" \\
        "tuned normal=artifacts/trot_0p5/validate/a1-random_force-trials.h5:normal"

Each row is ``label=FILE:controller``, or several ``FILE:controller`` joined by ``+`` (one
controller's seeds split over campaigns). Prints a markdown table: k/n, the rate with its
Wilson 95 % interval, the paired counts against the baseline (on the seeds both ran) and the
exact McNemar p; ``--against`` adds a second comparison column; ``--plot FILE.png`` draws the
rates with their intervals.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import h5py

from robustgait.validation.stats import mcnemar_exact_p, success


def outcomes(spec: str) -> tuple[str, dict[int, bool]]:
    label, rest = spec.split("=", 1)
    out: dict[int, bool] = {}
    for part in rest.split("+"):
        path, controller = part.rsplit(":", 1)
        with h5py.File(path) as h:
            g = h[controller]
            out.update(zip(g["seeds"][()].tolist(), g["survived"][()].tolist(), strict=True))
    return label, out


def plot(data: dict[str, dict[int, bool]], path: Path, title: str) -> None:
    """Success rates with Wilson 95 % intervals, one bar per row."""
    from robustgait.plots.figure import plt, save

    labels = list(data)
    stats = [success(data[label].values()) for label in labels]
    fig, ax = plt.subplots(figsize=(6.5, 0.45 * len(labels) + 1.2))
    y = range(len(labels))
    rates = [s.rate for s in stats]
    err = [[s.rate - s.ci_low for s in stats], [s.ci_high - s.rate for s in stats]]
    ax.barh(y, rates, xerr=err, color="0.7", edgecolor="k", capsize=3)
    for i, s in enumerate(stats):
        ax.text(s.ci_high + 0.01, i, f"{s.k}/{s.n}", va="center", fontsize=8)
    ax.set_yticks(list(y), labels, fontsize=8)
    ax.invert_yaxis()
    ax.set_xlabel("success (Wilson 95 %)")
    ax.set_xlim(0, 1)
    ax.set_title(title, fontsize=9)
    save(fig, path)


def paired(a: dict[int, bool], b: dict[int, bool]) -> tuple[int, int, int]:
    seeds = sorted(set(a) & set(b))
    only_a = sum(a[s] and not b[s] for s in seeds)
    only_b = sum(b[s] and not a[s] for s in seeds)
    return len(seeds), only_a, only_b


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("rows", nargs="+")
    ap.add_argument("--baseline", required=True)
    ap.add_argument("--against", default=None)
    ap.add_argument("--plot", type=Path, default=None)
    ap.add_argument("--title", default="")
    a = ap.parse_args()
    data = dict(outcomes(r) for r in a.rows)
    refs = [a.baseline] + ([a.against] if a.against else [])
    head = "| controller | success | rate [Wilson 95 %] |"
    for r in refs:
        head += f" vs {r}: only this / only {r}, McNemar p |"
    print(head)
    print("|" + " --- |" * (3 + len(refs)))
    for label, out in data.items():
        s = success(out.values())
        line = f"| {label} | {s.k}/{s.n} | {s.rate:.3f} [{s.ci_low:.3f}, {s.ci_high:.3f}] |"
        for r in refs:
            if r == label:
                line += " — |"
                continue
            n, only, only_ref = paired(out, data[r])
            line += f" {only} / {only_ref} of {n}, p = {mcnemar_exact_p(only, only_ref):.2g} |"
        print(line)
    if a.plot is not None:
        plot(data, a.plot, a.title)


if __name__ == "__main__":
    main()
