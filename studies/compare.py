"""One paired success table from several campaign artifacts (the same seeds, different specs).

    .venv/bin/python studies/compare.py --baseline "paper normal" \\
        "paper normal=artifacts/paper_trot_0p5/validate/a1-random_force-trials.h5:normal" \\
        "tuned normal=artifacts/trot_0p5/validate/a1-random_force-trials.h5:normal"

Each row is ``label=FILE:controller``. Prints a markdown table: k/n, the rate with its Wilson
95 % interval, the paired counts against the baseline (on the seeds both ran) and the exact
McNemar p; ``--against`` adds a second comparison column.
"""

from __future__ import annotations

import argparse

import h5py

from robustgait.validation.stats import mcnemar_exact_p, success


def outcomes(spec: str) -> tuple[str, dict[int, bool]]:
    label, rest = spec.split("=", 1)
    path, controller = rest.rsplit(":", 1)
    with h5py.File(path) as h:
        g = h[controller]
        return label, dict(zip(g["seeds"][()].tolist(), g["survived"][()].tolist(), strict=True))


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


if __name__ == "__main__":
    main()
