"""The correction inside the MPC's prediction (control/disturbance_observer.py): the predicted
force's cost offset against an MPC whose gravity offset was rebuilt with it, the observer's
estimate against a known force on the template, and the observer on the orbit against the
normal MPC."""

from __future__ import annotations

import copy
import dataclasses
from pathlib import Path

import numpy as np
import pytest

from robustgait.control.disturbance_observer import DisturbanceObserver
from robustgait.control.robust_law import RobustLaw
from robustgait.model.srb import NX, E_op
from robustgait.spec import Scenario
from robustgait.validation.srb import run_srb_trial


def test_disturbance_gain_is_the_rebuilt_prediction(loop, orbit) -> None:
    """g + Gamma_w w equals the linear term of an MPC whose prediction offset S_d was rebuilt
    with d_op + E_op w at every step (attitude rows included: the claim that only S_L meets
    the force's rows is checked, not assumed)."""
    mpc, Z, k, w = loop.mpc, orbit.Z, 23, np.array([25.0, -18.0, 4.0])
    x, st = Z[k, :NX], Z[k, NX:].reshape(2, 2)
    other = copy.deepcopy(mpc)
    acc, d = np.zeros(NX), E_op(mpc.params, mpc.dt) @ w
    A = np.eye(NX)
    A[0:3, 3:6] = A[6:9, 9:12] = mpc.dt * np.eye(3)  # eq. (26), written out here
    for i in range(mpc.N):
        acc = A @ acc + d
        other.Sd[i * NX : (i + 1) * NX] += acc
    other._condense_constants()
    np.testing.assert_allclose(
        mpc.build(k, x, st).g + mpc.disturbance_gain @ w, other.build(k, x, st).g,
        rtol=1e-10, atol=1e-8,
    )  # fmt: skip


def test_fast_and_general_solves_agree_with_a_disturbance(loop, orbit) -> None:
    """The compiled daqp path and the numpy path give the same u_0 with a predicted force."""
    Z, w = orbit.Z, np.array([40.0, 30.0, 0.0])
    for k in (0, 31):
        x, st = Z[k, :NX], Z[k, NX:].reshape(2, 2)
        fast = loop.mpc.solve(k, x, st, disturbance=w).u0
        general = loop.mpc.solve_general(k, x, st, disturbance=w).u0
        np.testing.assert_allclose(fast, general, atol=1e-7)
        nominal = loop.mpc.solve(k, x, st).u0
        # the MPC pushes against a predicted forward force, by a tenth of it or more on the
        # paper's weights (0.13 of it here; 0.43 on the tuned MPC)
        ahead = loop.mpc.solve(k, x, st, disturbance=np.array([40.0, 0.0, 0.0])).u0
        assert (ahead - nominal).reshape(4, 3)[:, 0].sum() < -0.1 * 40.0


def test_the_estimate_is_the_force_on_the_template(loop, orbit) -> None:
    """On the template the residual is exactly the last sample's horizontal force: with L = 1
    the estimate equals it to 1e-8 N at every sample; with L = 0.3 it converges geometrically;
    the vertical component stays zero."""
    Z, dt = orbit.Z, loop.sched.dt_s
    w = np.array([30.0, -20.0, 7.0])
    for gain, check in ((1.0, range(1, 40)), (0.3, (39,))):
        obs, z = DisturbanceObserver(gain, 1e3, loop.params.mass_kg), Z[0].copy()
        for i in range(40):
            k = i % loop.M
            est = obs.update(i * dt, z[:NX])
            if i in check:
                err = np.abs(est[0:2] - w[0:2]).max()
                tol = 1e-8 if gain == 1.0 else 1.01 * 30.0 * (1 - gain) ** i
                assert err <= tol, (gain, i, est)
                assert est[2] == 0.0
            u = loop.mpc.solve(k, z[:NX], z[NX:].reshape(2, 2), disturbance=est).u0
            obs.applied(u)
            z = loop.advance(k, z, u, w)


def test_the_observer_on_the_orbit_is_the_normal_mpc(spec, loop, orbit) -> None:
    """With no disturbance the template stays on its orbit, the estimate stays at 0, and the
    trial equals the normal MPC's to 1e-9."""
    scenario = Scenario(kind="none", duration_s=1.0)
    contact = np.array([loop.sched.contact(k) for k in range(loop.M)])
    normal = RobustLaw.zero(orbit.Z, contact)
    obs = dataclasses.replace(normal, name="observer", observer_gain=0.5)
    a = run_srb_trial(spec, scenario, normal, orbit.Z[0])
    b = run_srb_trial(spec, scenario, obs, orbit.Z[0])
    np.testing.assert_allclose(a.data["z_aug"], b.data["z_aug"], atol=1e-9)
    np.testing.assert_allclose(a.data["u"], b.data["u"], atol=1e-7)


def test_the_observer_rejects_a_gain_outside_the_unit_interval() -> None:
    with pytest.raises(ValueError, match="gain"):
        DisturbanceObserver(1.5, 60.0, 12.0)


def _estimates(obs: DisturbanceObserver, residuals: np.ndarray, dt: float = 0.01) -> np.ndarray:
    """The observer's x-y estimates fed the residuals (N) directly: each sample's velocity
    step is the residual's m dv / dt with no applied force."""
    v, out = np.zeros(2), []
    for i, r in enumerate(residuals):
        x = np.zeros(NX)
        x[3:5] = v
        out.append(obs.update(i * dt, x)[0:2])
        obs.applied(np.zeros(12))
        v = v + np.asarray(r) * dt / obs.mass_kg
    return np.array(out)


def test_the_innovation_limit_passes_a_slow_force_and_bounds_an_impact() -> None:
    """Innovation limit 20 N, L 0.2: a 0.5 N-per-sample ramp to 30 N is estimated exactly as
    by the linear filter (its innovation stays below 2.5 N); a single 200 N sample moves the
    estimate by L * 20 = 4 N instead of 40 N; without a limit the filter is the linear one."""
    ramp = np.stack([np.minimum(0.5 * np.arange(200), 30.0), np.zeros(200)], axis=1)
    lin = _estimates(DisturbanceObserver(0.2, 60.0, 12.0), ramp)
    lim = _estimates(DisturbanceObserver(0.2, 60.0, 12.0, innovation_N=20.0), ramp)
    np.testing.assert_array_equal(lin, lim)
    assert abs(lin[-1, 0] - 30.0) < 1e-6
    impact = np.zeros((6, 2))
    impact[2] = (200.0, -200.0)
    lin = _estimates(DisturbanceObserver(0.2, 60.0, 12.0), impact)
    lim = _estimates(DisturbanceObserver(0.2, 60.0, 12.0, innovation_N=20.0), impact)
    np.testing.assert_allclose(lin[3], [40.0, -40.0], rtol=1e-9)
    np.testing.assert_allclose(lim[3], [4.0, -4.0], rtol=1e-9)
    with pytest.raises(ValueError, match="innovation"):
        DisturbanceObserver(0.2, 60.0, 12.0, innovation_N=0.0)


def test_the_law_passes_the_innovation_limit_to_its_observer() -> None:
    """validate.observer_innovation_N, set as on the command line, reaches the trial's
    observer through the law's fields; a non-positive limit is a spec error."""
    from robustgait.spec import SpecError, load_spec
    from robustgait.validation.laws import observer_fields

    gait = Path(__file__).parents[1] / "gaits" / "trot_0p5.toml"
    s = load_spec(gait, ["validate.observer_innovation_N=25"])
    with pytest.raises(SpecError, match="observer_innovation_N"):
        load_spec(gait, ["validate.observer_innovation_N=-1"])
    law = RobustLaw.zero(np.zeros((60, NX)), np.ones((60, 4), dtype=bool))
    law = dataclasses.replace(law, name="observer", **observer_fields(0.2, 0.0, s))
    assert law.observer(12.0).innovation_N == 25.0
