"""The learned uncertainty set of the RL-based robust MPC: an MLP from an observation of the
loop to the p vertices of :class:`~robustgait.control.rmpc.RobustMPC`, and the planner that
puts the two together on the hot path.

Observation (:func:`observation`, 21 entries, each divided by its scale so that typical values
are of order one):

* the SRB state error ``x - x*_k`` (12): the distance from the orbit the MPC tracks;
* the gait phase ``(cos, sin)(2 pi k / M)`` (2);
* the last sample's one-step prediction error of the nominal Euler model (26) on ṙ and ω,
  divided by dt (6): a direct measurement of the unmodeled acceleration that the vertices
  describe (m/s², rad/s²);
* the commanded speed (1).

Network: ``2 x 128`` ReLU hidden layers, a linear output of 6p entries, clipped to [-1, 1]
and multiplied by the bound ``d_max`` (6,) of each vertex entry. That is exactly the
deterministic action of the training library's Gaussian policy (its mean, clipped to the action
box); ``tests/test_rmpc_policy.py`` checks the numpy forward pass against it to 1e-6.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from robustgait.control.mpc import N_PER_STEP, ConvexMPC, MPCSolution
from robustgait.control.rmpc import D_DIM, RobustMPC
from robustgait.model.srb import NX, A_op, d_op

__all__ = ["OBS_DIM", "LearnedRMPC", "VertexNetwork", "observation"]

OBS_DIM = NX + 2 + D_DIM + 1


def observation(
    dx: np.ndarray, k: int, M: int, pred_err: np.ndarray, speed_mps: float, scale: np.ndarray
) -> np.ndarray:
    """The network's input (module text): ``dx = x - x*_k`` (12), the prediction error (6)
    on (ṙ, ω) per second, the commanded speed; divided entrywise by ``scale`` (21,)."""
    ph = 2.0 * np.pi * (k % M) / M
    raw = np.concatenate([dx, [np.cos(ph), np.sin(ph)], pred_err, [speed_mps]])
    return raw / scale


@dataclass(frozen=True)
class VertexNetwork:
    """The MLP of the module text: ``weights[i]`` (out, in) and ``biases[i]`` per layer."""

    weights: tuple[np.ndarray, ...]
    biases: tuple[np.ndarray, ...]
    d_max: np.ndarray  # (6,) bound of every vertex entry
    obs_scale: np.ndarray  # (21,)
    x_star: np.ndarray  # (M+1, 12) the orbit x*_k of the observation's state error
    p: int

    def __post_init__(self) -> None:
        if self.weights[0].shape[1] != OBS_DIM or self.weights[-1].shape[0] != D_DIM * self.p:
            raise ValueError(
                f"a vertex network maps {OBS_DIM} observations to {D_DIM} x p outputs; got "
                f"{self.weights[0].shape[1]} -> {self.weights[-1].shape[0]} for p = {self.p}"
            )

    @classmethod
    def zero(cls, p: int, d_max, obs_scale, x_star, hidden=(128, 128)) -> VertexNetwork:
        """A network whose vertices are all zero (the normal MPC)."""
        sizes = (OBS_DIM, *hidden, D_DIM * p)
        w = tuple(np.zeros((b, a)) for a, b in zip(sizes[:-1], sizes[1:], strict=True))
        b = tuple(np.zeros(n) for n in sizes[1:])
        f64 = np.float64
        return cls(w, b, np.asarray(d_max, f64), np.asarray(obs_scale, f64),
                   np.asarray(x_star, f64), p)  # fmt: skip

    def orbit_mean(self, speed_mps: float) -> VertexNetwork:
        """The constant network of this network's mean action on the nominal orbit: the
        observation at x = x*_k with no prediction error and the commanded speed, averaged
        over the M phases of ``x_star``. An ablation: the same vertex set at every sample,
        whatever the state (zero hidden weights, the mean as the output's bias)."""
        M = self.x_star.shape[0] - 1
        dx, err = np.zeros(NX), np.zeros(D_DIM)
        obs = [observation(dx, k, M, err, speed_mps, self.obs_scale) for k in range(M)]
        mean = np.mean([self.action(o) for o in obs], axis=0)
        const = VertexNetwork.zero(self.p, self.d_max, self.obs_scale, self.x_star,
                                   tuple(W.shape[0] for W in self.weights[:-1]))  # fmt: skip
        return dataclasses.replace(const, biases=(*const.biases[:-1], mean))

    def digest(self) -> str:
        """sha256 of every array: names the weights a campaign record was run with."""
        import hashlib

        h = hashlib.sha256()
        for a in (*self.weights, *self.biases, self.d_max, self.obs_scale, self.x_star):
            h.update(np.ascontiguousarray(a, dtype=float).tobytes())
        return h.hexdigest()

    def action(self, obs: np.ndarray) -> np.ndarray:
        """The clipped output in [-1, 1] (6p,): the deterministic action."""
        h = obs
        for W, b in zip(self.weights[:-1], self.biases[:-1], strict=True):
            h = np.maximum(W @ h + b, 0.0)
        return np.clip(self.weights[-1] @ h + self.biases[-1], -1.0, 1.0)

    def vertices(self, action: np.ndarray) -> np.ndarray:
        """Vertices (p, 6) of an action in [-1, 1]^(6p)."""
        return np.clip(action, -1.0, 1.0).reshape(self.p, D_DIM) * self.d_max


@dataclass
class LearnedRMPC:
    """The RL-based robust MPC: at every sample the network's vertices, then the robust QP.

    It has the normal MPC's interface (``solve``, ``project``, ``params``, ``sched``), so the
    layered loop runs it in place of a :class:`ConvexMPC`. ``pending_action``: set by a
    training environment before a sample, it replaces the network's output for that sample
    (the observation is the same, :meth:`observe`).
    """

    rmpc: RobustMPC
    net: VertexNetwork
    pending_action: np.ndarray | None = None
    last_vertices: np.ndarray = field(default_factory=lambda: np.zeros((1, D_DIM)))
    _pred: np.ndarray | None = None  # the nominal prediction of x at the next sample
    _A: np.ndarray = field(init=False, repr=False)
    _dop: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self._A, self._dop = A_op(self.mpc.dt), d_op(self.mpc.params, self.mpc.dt)

    @property
    def mpc(self) -> ConvexMPC:
        return self.rmpc.mpc

    @property
    def params(self):
        return self.mpc.params

    @property
    def sched(self):
        return self.mpc.sched

    def reset(self) -> None:
        self._pred, self.pending_action = None, None

    def observe(self, k: int, x: np.ndarray) -> np.ndarray:
        """The network's observation at sample k and state x (:func:`observation`)."""
        M = self.sched.M
        if self._pred is None:
            err = np.zeros(D_DIM)
        else:
            e = (x - self._pred) / self.mpc.dt
            err = np.concatenate([e[3:6], e[9:12]])
        return observation(
            x - self.net.x_star[k % M], k, M, err, self.sched.speed_mps, self.net.obs_scale
        )

    def solve(
        self,
        k: int,
        x: np.ndarray,
        stance_xy: np.ndarray,
        v_offset: np.ndarray | None = None,
        ref_offset: np.ndarray | None = None,
        disturbance: np.ndarray | None = None,
    ) -> MPCSolution:
        """u_0 of the robust MPC with the vertices of this sample's observation. It has no
        tracked-velocity channel and no observer (``ref_offset`` and ``disturbance`` must be
        None; the RMPC laws have neither: its vertices are its model of what is unknown)."""
        if ref_offset is not None or disturbance is not None:
            raise ValueError("the RL-based robust MPC has no tracked-velocity or observer channel")
        if self.pending_action is not None:
            a, self.pending_action = self.pending_action, None
        else:
            a = self.net.action(self.observe(k, x))
        d = self.net.vertices(a)
        self.last_vertices = d
        sol = self.rmpc.solve(k, x, stance_xy, v_offset, d)
        data = self.rmpc.last_data
        # the nominal model's prediction of the next sample under the applied u_0
        u0 = sol.U[:N_PER_STEP]
        self._pred = self._A @ data.x0 + self._dop + data.Su[:NX, :N_PER_STEP] @ u0
        if self.mpc.reanchored:  # build() re-anchored x: back to the loop's coordinates
            self._pred[0:2] += x[0:2]
        return sol

    def project(self, u: np.ndarray, contact: np.ndarray) -> tuple[np.ndarray, bool]:
        return self.mpc.project(u, contact)
