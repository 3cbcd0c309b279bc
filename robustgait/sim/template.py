"""The closed loop of the nonlinear SRB template with the MPC, eq. (6)-(7).

The loop runs in coordinates that move with the reference: the reference COM sits at the
horizontal origin at every sample, so the closed loop is M-periodic. Its state is augmented
with the footholds of the two stance legs (``docs/design.md``, Trap 1):

    z = col(x~ (12), p_front (2), p_rear (2))   (n = 16)

where ``x~`` is the SRB state with the horizontal position taken relative to the reference.
The footholds are chosen at touchdown by Raibert's heuristic from the state at that sample and
then stay fixed in the world (so they drift backward at the reference speed in these
coordinates). The perturbed closed loop is ``z_{k+1} = F_k(z_k, v_k, w_k)`` with
``u_k = pi(k, x_k) + v_k`` (eq. 7), ``v`` acting on stance legs only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robustgait.control.mpc import ConvexMPC, MPCSolution
from robustgait.control.qp import QPResult
from robustgait.model.schedule import TrotSchedule, raibert_foothold
from robustgait.model.srb import NX, SRBParams, srb_step, srb_step_compiled

N_AUG = NX + 4


@dataclass(frozen=True)
class StepResult:
    z_next: np.ndarray
    u: np.ndarray  # applied forces (12,), N
    mpc: MPCSolution


class TemplateLoop:
    """Nonlinear SRB + MPC + Raibert foot placement, one sample at a time."""

    def __init__(self, mpc: ConvexMPC, rk4_substeps: int, compiled: bool = False) -> None:
        """``compiled`` integrates with the kernel (:func:`srb_step_compiled`, equal to
        rounding): for the tune stage's many evaluations."""
        self.params: SRBParams = mpc.params
        self._plant = srb_step_compiled if compiled else srb_step
        self.sched: TrotSchedule = mpc.sched
        self.mpc = mpc
        self.substeps = rk4_substeps
        self.M = self.sched.M

    # ------------------------------------------------------------------------------------
    def footholds(self, k: int, x: np.ndarray) -> np.ndarray:
        """Raibert footholds (2, 2) of the stance legs of sample k, chosen from state x."""
        legs = self.sched.stance_legs(k)
        return np.array(
            [raibert_foothold(self.params, self.sched, leg, x[0:2], x[3:5], x[8]) for leg in legs]
        )

    def initial_state(self) -> np.ndarray:
        """Standing on the reference at the commanded speed, footholds by Raibert."""
        x = np.zeros(NX)
        x[2] = self.params.com_height_m
        x[3] = self.sched.speed_mps
        return np.concatenate([x, self.footholds(0, x).reshape(-1)])

    def stance_mask(self, k: int) -> np.ndarray:
        """(12,) 1 on the force components of stance legs at sample k."""
        return np.repeat(self.sched.contact(k), 3).astype(float)

    def feet_world(self, k: int, z: np.ndarray) -> np.ndarray:
        """(..., 4, 3) foot positions for the plant; swing feet carry no force (placeholder 0)."""
        feet = np.zeros((*z.shape[:-1], 4, 3), dtype=z.dtype)
        for s, leg in enumerate(self.sched.stance_legs(k)):
            feet[..., leg, 0:2] = z[..., NX + 2 * s : NX + 2 * s + 2]
        return feet

    def advance(
        self, k: int, z: np.ndarray, u: np.ndarray, w: np.ndarray, dp: np.ndarray | None = None
    ) -> np.ndarray:
        """Plant step, shift with the reference, and foothold choice at touchdown; ``dp``
        (2, 2), when given, is added to the new footholds (the foothold channel of
        :mod:`robustgait.analysis.foothold_channel`; ignored unless k + 1 is a touchdown).
        z (B, 16), u (B, 12) and w (B, 3) advance B states at once (the complex-step Jacobians
        of :func:`robustgait.analysis.jacobians.step_jacobians`)."""
        x = self._plant(
            self.params, z[..., :NX], u, w, self.feet_world(k, z), self.sched.dt_s, self.substeps
        )
        shift = self.sched.speed_mps * self.sched.dt_s
        x = x.copy()
        x[..., 0] = x[..., 0] - shift
        if self.sched.is_touchdown(k + 1):
            if x.ndim == 1:
                p = self.footholds(k + 1, x).reshape(-1)
            else:
                p = np.stack([self.footholds(k + 1, xi).reshape(-1) for xi in x])
            if dp is not None:
                p = p + dp.reshape(-1)
        else:
            p = z[..., NX:].copy()
            p[..., 0::2] = p[..., 0::2] - shift
        return np.concatenate([x, p], axis=-1)

    def step(
        self,
        k: int,
        z: np.ndarray,
        v: np.ndarray | None = None,
        w: np.ndarray | None = None,
    ) -> StepResult:
        """z_{k+1} = F_k(z_k, v_k, w_k) with the MPC solved by the configured backend."""
        sol = self.mpc.solve(k, z[:NX], z[NX:].reshape(2, 2))
        u = sol.u0 if v is None else sol.u0 + self.stance_mask(k) * v
        w = np.zeros(3) if w is None else w
        return StepResult(self.advance(k, z, u, w), u, sol)

    def step_at_active_set(
        self, k: int, z: np.ndarray, v: np.ndarray, w: np.ndarray, qp: QPResult
    ) -> np.ndarray:
        """F_k with the QP re-solved at a fixed active set (any dtype, for complex steps)."""
        data = self.mpc.build(k, z[:NX], z[NX:].reshape(2, 2))
        U = self.mpc.solve_at_active_set(data, qp)
        u = self.mpc.first_input(data, U) + self.stance_mask(k) * v
        return self.advance(k, z, u, w)
