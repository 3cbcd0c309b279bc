"""The compiled kernels' cache follows their source (:mod:`robustgait.jit`).

numba keys a cached kernel on its own file: a caller cached before its callee (in another
file) was edited would keep the old arithmetic. Here a copy of the package runs the MPC's
interior solve (which calls the Cholesky of ``control/dense_kernels.py``) in a fresh process,
again unchanged (loaded from the cache), and once more after the copy's Cholesky is edited.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import robustgait

RUN = """
import json
import numpy as np
from robustgait.control import mpc_kernels
n = 3
H, g = np.diag([4.0, 9.0, 16.0]), np.array([-4.0, -9.0, -16.0])
L, U = np.zeros((n, n)), np.zeros(n)
mpc_kernels.interior_solution(H, g, np.zeros((1, n)), np.ones(1), -np.full(n, 9.0),
                              np.full(n, 9.0), L, U)
print(json.dumps([U.tolist(), sum(mpc_kernels.interior_solution.stats.cache_hits.values())]))
"""


def _run(root: Path) -> tuple[list[float], int]:
    """(U, cache hits of the caller) of one fresh process on the package copy at ``root``."""
    out = subprocess.run(
        [sys.executable, "-c", RUN], cwd=root, env={"PYTHONPATH": str(root)}, check=True,
        capture_output=True, text=True,
    ).stdout  # fmt: skip
    values, hits = json.loads(out)
    return values, hits


def test_editing_a_callee_recompiles_its_callers(tmp_path: Path) -> None:
    pkg = tmp_path / "robustgait"
    shutil.copytree(Path(robustgait.__file__).parent, pkg,
                    ignore=shutil.ignore_patterns("__pycache__"))  # fmt: skip
    first, hits = _run(tmp_path)
    assert first == [1.0, 1.0, 1.0] and hits == 0
    again, hits = _run(tmp_path)
    assert again == first and hits > 0  # the cache is used
    source = pkg / "control" / "dense_kernels.py"
    text = source.read_text()
    assert "L[i, j] = s / ljj" in text and "y[i] = s / L[i, i]" in text
    # Cholesky of 4 H instead of H: the caller's U = -H⁻¹ g becomes a quarter
    source.write_text(text.replace("ljj = math.sqrt(s)", "ljj = 2.0 * math.sqrt(s)"))
    edited, hits = _run(tmp_path)
    assert edited == [0.25, 0.25, 0.25] and hits == 0
