"""The two README commands on a fresh clone: the wall time of ``make run`` (installing what it
needs) and of ``make test``, and the tests that passed.

Clones this repository's HEAD into a temporary folder, runs ``make run`` then ``make test``
there with nothing of this checkout's environment (its virtualenv, caches, artifacts), and
prints both times; ``--record FILE`` writes them as a fact record. The machine is shared:
quote the run with the machine quiet. Usage::

    python bench/bench_fresh.py [--record docs/results/records/speed_fresh.json]
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def timed(cmd: list[str], cwd: Path, env: dict[str, str]) -> tuple[float, str]:
    t0 = time.perf_counter()
    p = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        sys.exit(f"{' '.join(cmd)} failed in {cwd} (exit {p.returncode}):\n{p.stdout[-3000:]}"
                 f"{p.stderr[-3000:]}")  # fmt: skip
    return wall, p.stdout + p.stderr


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--record", type=Path, default=None, help="write a fact record")
    args = parser.parse_args()
    env = {k: v for k, v in os.environ.items()
           if k not in ("VIRTUAL_ENV", "PYTHONPATH", "NUMBA_CACHE_DIR")}  # fmt: skip
    env["PATH"] = os.pathsep.join(p for p in env.get("PATH", "").split(os.pathsep)
                                  if ".venv" not in p)  # fmt: skip
    commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True,
                            text=True, check=True).stdout.strip()  # fmt: skip
    with tempfile.TemporaryDirectory() as tmp:
        clone = Path(tmp) / "clone"
        subprocess.run(["git", "clone", "-q", str(ROOT), str(clone)], check=True)
        run_s, _ = timed(["make", "run"], clone, env)
        print(f"make run, fresh clone of {commit[:7]}: {run_s:.1f} s")
        test_s, text = timed(["make", "test"], clone, env)
        passed = re.findall(r"(\d+) passed", text)
        n = int(passed[-1]) if passed else 0
        print(f"make test: {test_s:.1f} s, {n} passed")
    if args.record is not None:
        from robustgait.validation.facts import write_measured

        write_measured(args.record, "the two README commands, fresh clone", {
            "fresh.commit": commit, "fresh.make_run_s": run_s, "fresh.make_test_s": test_s,
            "fresh.tests_passed": n})  # fmt: skip


if __name__ == "__main__":
    main()
