"""An estimate of the horizontal force on the COM, for the MPC's prediction (controller
``observer``): the correction inside the MPC's prediction rather than added to its first input.

The velocity rows of eq. (26) are exact for a force held over a sample: the SRB's translational
dynamics are linear, m (v_{k+1} - v_k) / dt = sum_j f_xy,j + w_xy. So the residual

.. math:: r_k = m (v_k - v_{k-1}) / (t_k - t_{k-1}) - \\sum_j f_{xy,j,k-1}

is the mean horizontal force the model did not know over the last sample: on the template
exactly the disturbance w_{k-1}; on the A1 also what the WBC did not deliver of the MPC's
forces and what the legs' own dynamics add. A first-order filter with gain L,

.. math:: \\hat w_k = \\hat w_{k-1} + L (r_k - \\hat w_{k-1}),

each component clipped to ``max_N``, is the estimate the MPC holds constant over its horizon
(:meth:`~robustgait.control.mpc.ConvexMPC.solve`'s ``disturbance``): the random force is an
Ornstein-Uhlenbeck process of 0.5 s correlation, the horizon 44 ms. The MPC then plans its
forces against the estimate within its cones, so its constraints stay the QP's own. The
vertical row is left out: gravity is known, and the A1's vertical residual is mostly impacts.

With ``innovation_N`` the innovation r_k - w_hat_{k-1} is clipped componentwise to that size
before the gain (a Huber-type update): a slow force passes unchanged, while one sample's
impact moves the estimate by at most L times the limit. On 6.25 cm blocks the A1's residual
is impulsive (x: median |r| 9 N, p99 105 N, max 211 N over a 12 s trial; its sample-to-sample
change 19 N rms against 7 N under the 65 N random force), so the linear filter carries the
impacts into the plan. Below the limit the filter is the linear one the analysis designs on.
"""

from __future__ import annotations

import numpy as np


class DisturbanceObserver:
    """The filter of the module text; one per trial (it has state)."""

    def __init__(
        self, gain: float, max_N: float, mass_kg: float, innovation_N: float | None = None
    ) -> None:
        if not 0.0 < gain <= 1.0:
            raise ValueError(f"observer gain {gain} outside (0, 1]")
        if innovation_N is not None and not innovation_N > 0.0:
            raise ValueError(f"observer innovation limit {innovation_N} N is not positive")
        self.gain, self.max_N, self.mass_kg = gain, max_N, mass_kg
        self.innovation_N = innovation_N
        self.estimate = np.zeros(3)
        self._now: tuple[float, np.ndarray] | None = None  # (t, v_xy) of the current sample
        self._last: tuple[float, np.ndarray, np.ndarray] | None = None  # (t, v_xy, f_xy)

    def update(self, t_s: float, x: np.ndarray) -> np.ndarray:
        """w_hat (3,) for the sample at time t with SRB state x (eq. 25), from the previous
        sample's state and applied forces (:meth:`applied`)."""
        if self._last is not None and t_s > self._last[0]:
            t0, v0, f0 = self._last
            r = self.mass_kg * (x[3:5] - v0) / (t_s - t0) - f0
            innovation = r - self.estimate[0:2]
            if self.innovation_N is not None:
                innovation = np.clip(innovation, -self.innovation_N, self.innovation_N)
            est = self.estimate[0:2] + self.gain * innovation
            self.estimate[0:2] = np.clip(est, -self.max_N, self.max_N)
        self._now = (t_s, np.array(x[3:5], dtype=float))
        return self.estimate.copy()

    def applied(self, u: np.ndarray) -> None:
        """Record the forces (12,) applied from the current sample on."""
        if self._now is None:
            raise RuntimeError("DisturbanceObserver.applied before update")
        t, v = self._now
        self._last = (t, v, np.asarray(u, dtype=float).reshape(4, 3)[:, 0:2].sum(axis=0))


def stance_split(legs: np.ndarray) -> np.ndarray:
    """(12, 2): -w_xy split equally over the stance legs ``legs`` (4,) bool, the observer's
    feedforward at share 1 (:meth:`~robustgait.control.robust_law.RobustLaw.observer_force`
    applies it; the analysis linearizes it)."""
    legs = np.asarray(legs, dtype=bool)
    F = np.zeros((12, 2))
    for leg in np.flatnonzero(legs):
        F[3 * leg : 3 * leg + 2] = -np.eye(2) / max(int(legs.sum()), 1)
    return F
