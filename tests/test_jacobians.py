"""The batched complex steps of :mod:`robustgait.analysis.jacobians` against one column at a time.

The step Jacobians (eq. 28-30's closed loop, in the augmented state of trap 1) are taken in two
batched calls per sample: the MPC's first input through one KKT solve of 16 complex problems,
and the plant through one step of 25 complex states. Each batch must equal the same quantity
computed state by state, and the chain rule A = F_z + B D_u must equal the complex step through
the whole step at a fixed active set.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from robustgait.analysis.jacobians import (
    complex_step_jacobian,
    first_input_at_active_set,
    input_jacobian,
    step_jacobians,
)
from robustgait.assemble import template_loop
from robustgait.model.srb import NW, NX

SAMPLES = (0, 7, 29)  # a touchdown, mid-stance, the step into the next touchdown


def _complex_batch(z: np.ndarray, rows: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return z + 1e-3 * rng.standard_normal((rows, z.size)) + 1j * rng.standard_normal((rows, z.size))


@pytest.mark.parametrize("compiled", [False, True])
@pytest.mark.parametrize("k", SAMPLES)
def test_batched_advance_equals_one_state_at_a_time(spec, orbit, k, compiled) -> None:
    loop = template_loop(spec, compiled=compiled)
    Z = _complex_batch(orbit.Z[k], 5, k)
    U = orbit.U[k] + 1j * np.random.default_rng(1).standard_normal((5, 12)) * loop.stance_mask(k)
    W = 1j * np.random.default_rng(2).standard_normal((5, NW))
    batch = loop.advance(k, Z, U, W)
    one = np.stack([loop.advance(k, Z[i], U[i], W[i]) for i in range(5)])
    assert batch.shape == (5, NX + 4)
    np.testing.assert_array_equal(batch, one)


@pytest.mark.parametrize("k", SAMPLES)
def test_step_jacobians_equal_the_complex_step_through_the_whole_step(loop, orbit, k) -> None:
    """A = F_z + B D_u (and B, E from the batched plant step) against complex steps of
    ``step_at_active_set``, one column at a time."""
    z, qp = orbit.Z[k], orbit.solutions[k].qp
    A, B, E, D_u = step_jacobians(loop, k, z, qp)
    zero_v, zero_w = np.zeros(12), np.zeros(NW)
    A_ref = complex_step_jacobian(lambda zc: loop.step_at_active_set(k, zc, zero_v, zero_w, qp), z)
    B_ref = complex_step_jacobian(lambda vc: loop.step_at_active_set(k, z, vc, zero_w, qp), zero_v)
    E_ref = complex_step_jacobian(lambda wc: loop.step_at_active_set(k, z, zero_v, wc, qp), zero_w)
    for got, ref in ((A, A_ref), (B, B_ref), (E, E_ref)):
        np.testing.assert_allclose(got, ref, rtol=1e-10, atol=1e-12 * np.abs(ref).max())
    assert np.abs(A).max() > 0.5 and np.abs(B).max() > 0 and np.abs(E).max() > 0


def test_batched_input_jacobian_equals_column_by_column_at_an_active_set(loop, orbit) -> None:
    """The orbit's QPs have no active inequality (Assumption 2), so the KKT system with active
    rows and bounds is exercised on an active set chosen here: two friction rows and one force
    bound held at their limits."""
    k = 7
    qp = orbit.solutions[k].qp
    rows, bounds = qp.active_rows.copy(), qp.active_bounds.copy()
    rows[[0, 5]] = True
    bounds[2] = True
    active = dataclasses.replace(qp, active_rows=rows, active_bounds=bounds)
    for q in (qp, active):
        z = orbit.Z[k]
        got, value = input_jacobian(loop, k, q, z, value=True)
        ref = complex_step_jacobian(lambda zc, q=q: first_input_at_active_set(loop, k, q, zc), z)
        np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max())
        u0 = first_input_at_active_set(loop, k, q, z)
        np.testing.assert_allclose(value, u0, rtol=1e-12, atol=1e-12 * np.abs(u0).max())
    # the active set changes the answer, so the test above is not the unconstrained one twice
    assert np.abs(input_jacobian(loop, k, active, z) - input_jacobian(loop, k, qp, z)).max() > 1e-3
