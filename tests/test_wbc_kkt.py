"""The WBC's certified KKT fast path against daqp on recorded WBC QPs.

The fast path (``_DaqpBackend``, :func:`robustgait.control.wbc.backends.kkt_solve`) solves the
QP on the previous solve's working set and accepts the point only when the KKT conditions
certify it optimal. Here the QPs of three closed-loop runs (standing; trotting on flat ground;
trotting under an 80 N random force, which drives torque limits, normal-force bounds and
friction-cone rows active) are replayed in order, the working set carried from daqp's
multipliers as the controller does, and every accepted point is compared with daqp's solution
of the same QP and its certificate re-checked here with numpy.
"""

from __future__ import annotations

from pathlib import Path

import daqp
import mujoco
import numpy as np
import pytest

from robustgait.assemble import layered_loop, trot_schedule
from robustgait.control.robust_law import RobustLaw
from robustgait.control.wbc import WBCStatus, WholeBodyController
from robustgait.control.wbc.backends import (
    KKT_DUAL_TOL,
    KKT_EQ_TOL,
    KKT_OK,
    KKT_PRIMAL_TOL,
    kkt_solve,
)
from robustgait.sim.a1 import load_model
from robustgait.sim.disturbances import RandomForce
from robustgait.sim.layered import LayeredConfig
from robustgait.validation.a1 import build_scene

DATA = Path(__file__).parent / "data"
# Accepted points against daqp (its primal tolerance is 1e-6). Measured: <= 4e-12 with no
# inequality in the working set; with some, <= 1e-9 on these runs and 1.4e-8 (a δ entry, 12
# rows in the set) on a 7 s random-force run at 80 N.
X_ATOL_FREE = 1e-10  # N m, N, m/s²: no active inequality (the same equality-constrained QP)
X_ATOL_ACTIVE = 1e-7  # with active bounds / cone rows (both solvers stop at their tolerances)
MIN_ACCEPTED_FLAT = 0.99  # trotting on flat ground: the previous working set is almost always it
RANDOM_FORCE_N, RANDOM_SEED = 80.0, 3  # hard enough to saturate torques and the friction cone
TOL = np.array([KKT_PRIMAL_TOL, KKT_DUAL_TOL, KKT_EQ_TOL])


def _loop_qps(spec, seconds: float, force: RandomForce | None) -> list[tuple[np.ndarray, ...]]:
    Z = np.load(DATA / "loop_reference.npz")["Z"]
    law = RobustLaw.zero(Z, trot_schedule(spec).contact_table())
    loop = layered_loop(
        spec, law, build_scene(spec.scenario("flat")), force, LayeredConfig(diagnostics=False)
    )
    out = []
    for _ in range(round(seconds / loop.h)):
        loop.tick()
        out.append(loop.wbc.qp_arrays(loop.contact))
    return out


def _standing_qps() -> list[tuple[np.ndarray, ...]]:
    model = load_model()
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    mujoco.mj_forward(model, data)
    wbc = WholeBodyController(model)
    hold = wbc.hold_targets(data)
    out = []
    for _ in range(300):
        wbc.advance(data, hold)
        out.append(wbc.qp_arrays(hold.stance))
    return out


@pytest.fixture(scope="module")
def runs(spec) -> dict[str, list[tuple[np.ndarray, ...]]]:
    force = RandomForce(RANDOM_FORCE_N, 0.5, 10.0, RANDOM_SEED)
    return {
        "standing": _standing_qps(),
        "flat": _loop_qps(spec, 1.0, None),
        "random_force": _loop_qps(spec, 4.0, force),
    }


def _certified(H, A, bu, bl, n_eq, x) -> None:
    """The certificate's primal part re-checked: bounds, cone rows, equality rows."""
    n = H.shape[0]
    assert np.all(x >= bl[:n] - KKT_PRIMAL_TOL) and np.all(x <= bu[:n] + KKT_PRIMAL_TOL)
    assert np.all(A[n_eq:] @ x <= KKT_PRIMAL_TOL)
    np.testing.assert_allclose(A[:n_eq] @ x, bu[n : n + n_eq], rtol=0, atol=KKT_EQ_TOL)


def _replay(qps):
    """Per QP: (accepted, x_kkt, x_daqp, daqp's active bounds, its active cone rows); the
    last three None where daqp finds the QP infeasible."""
    ws_of: dict[tuple[int, int], np.ndarray] = {}
    rows = []
    for H, g, A, bu, bl, sense in qps:
        n = H.shape[0]
        n_eq = int(np.sum(sense == 5))
        n_g = A.shape[0] - n_eq
        ws = ws_of.setdefault((n, n_g), np.zeros(n + n_g, dtype=np.int8))
        x, lam = np.zeros(n), np.zeros(A.shape[0])
        code = kkt_solve(
            np.diag(H).copy(), g, A, bu[n : n + n_eq].copy(), bl[:n].copy(), bu[:n].copy(),
            n_eq, ws, TOL, x, lam,
        )  # fmt: skip
        x_d, _, flag, info = daqp.solve(H, g, A, bu, bl, sense)
        if flag < 1:  # infeasible (the controller's fallback): nothing may be certified
            assert code != KKT_OK
            rows.append((False, x, None, None, None))
            continue
        lam_d = info["lam"]
        if code == KKT_OK:
            _certified(H, A, bu, bl, n_eq, x)
        rows.append((code == KKT_OK, x, np.asarray(x_d), lam_d[:n] != 0, lam_d[n + n_eq :] != 0))
        ws[:n] = np.sign(lam_d[:n])  # the controller's update of its guess
        ws[n:] = lam_d[n + n_eq :] != 0
    return rows


@pytest.mark.parametrize("name", ["standing", "flat", "random_force"])
def test_accepted_points_match_daqp(runs, name: str) -> None:
    rows = _replay(runs[name])
    accepted = [r for r in rows if r[0]]
    for _, x, x_d, bounds, cone in accepted:
        tol = X_ATOL_ACTIVE if (bounds.any() or cone.any()) else X_ATOL_FREE
        np.testing.assert_allclose(x, x_d, rtol=0, atol=tol)
    if name != "random_force":
        assert len(accepted) >= MIN_ACCEPTED_FLAT * len(rows)
        return
    # the hard run exercises the certificate with each kind of inequality in the working set
    tau_active = [r for r in accepted if r[3][:12].any()]
    fz_active = [r for r in accepted if r[3][12:].any()]
    cone_active = [r for r in accepted if r[4].any()]
    assert tau_active and fz_active and cone_active
    assert len(accepted) < len(rows)  # and rejects stale working sets (daqp solves those)


def test_fast_path_and_daqp_give_the_same_closed_loop() -> None:
    """Standing 0.3 s with and without the fast path: the same torques to round-off."""
    model = load_model()
    taus = {}
    for fast in (True, False):
        data = mujoco.MjData(model)
        mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
        mujoco.mj_forward(model, data)
        wbc = WholeBodyController(model)
        wbc.kkt_fast_path = fast
        hold = wbc.hold_targets(data)
        outs = [wbc.advance(data, hold) for _ in range(300)]
        assert all(o.status == WBCStatus.SOLVED for o in outs)
        assert all(o.n_iter == 0 for o in outs if o.fast_path)  # no daqp iteration ran
        assert fast or not any(o.fast_path for o in outs)
        assert (wbc.n_fast > 290) if fast else (wbc.n_fast == 0)
        taus[fast] = np.array([o.tau for o in outs])
    np.testing.assert_allclose(taus[True], taus[False], rtol=0, atol=X_ATOL_FREE)
