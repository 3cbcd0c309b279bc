"""The A1 loop as a reinforcement-learning environment for the vertex network.

One step is one MPC sample (6.25 ms): the action (6p entries in [-1, 1]) is the vertices of
:class:`~robustgait.control.rmpc.RobustMPC` for that sample, the observation the one the
deployed network sees (:meth:`~robustgait.control.vertex_policy.LearnedRMPC.observe`, taken
at the same point of the loop: after ``mj_step1`` of the step that starts the sample). An
episode is ``rmpc.episode_s`` on a new random block terrain (``rmpc.block_height_m``, seed
drawn from the environment's generator), optionally with the random force; it ends at the
first failure of the trial's criteria (:func:`~robustgait.validation.a1.check_failure`, a
robot link on the ground, a diverged simulation or a failed QP).

Reward per sample: ``1 - rmpc.reward_velocity (|v_xy - v*| / 0.5 m/s)²`` (alive, and at the
commanded velocity: the velocity is the cause of every failure the campaigns logged), and
``-rmpc.fall_penalty`` on the failing sample.
"""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import mujoco
import numpy as np

from robustgait.assemble import disturbance, layered_config, layered_loop
from robustgait.control.mpc import MPCError
from robustgait.control.rmpc import D_DIM
from robustgait.control.robust_law import RobustLaw
from robustgait.control.vertex_policy import OBS_DIM, VertexNetwork
from robustgait.spec import GaitSpec, Scenario
from robustgait.validation.a1 import build_scene, check_failure
from robustgait.validation.robot import robot_source

VELOCITY_BUDGET_MPS = 0.5


def training_scenario(spec: GaitSpec, seed: int) -> Scenario:
    """The episode's terrain (and force): ``[rmpc]``'s block height, length and force."""
    r = spec.rmpc
    return Scenario(
        kind="random_force" if r.random_force_N > 0 else "none",
        duration_s=r.episode_s,
        max_N=r.random_force_N,
        terrain=True,
        terrain_block_height_m=r.block_height_m,
        terrain_length_m=r.terrain_length_m,
        seed=seed,
    )


class RMPCEnv(gym.Env):
    """The environment of the module text. ``Z`` (M+1, 16) and ``contact`` (M, 4) are the
    gait artifact's orbit and schedule; ``x_star`` (M+1, 12) the network's orbit."""

    metadata: dict = {}

    def __init__(self, spec: GaitSpec, Z: np.ndarray, contact: np.ndarray, p: int) -> None:
        self.spec, self.p = spec, p
        r = spec.rmpc
        self.net = VertexNetwork.zero(p, np.asarray(r.d_max), np.asarray(r.obs_scale),
                                      Z[:, :12], tuple(r.hidden_units))  # fmt: skip
        self.law = dataclasses.replace(RobustLaw.zero(Z, contact), name=f"rmpc{p}", rmpc=self.net)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (OBS_DIM,), dtype=np.float64)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (D_DIM * p,), dtype=np.float64)
        self.loop = None
        self._bad_qacc = int(mujoco.mjtWarning.mjWARN_BADQACC)

    # ------------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        terrain_seed = int(self.np_random.integers(0, 2**31 - 1))
        sc = training_scenario(self.spec, terrain_seed)
        config = layered_config(self.spec)
        force = disturbance(sc, config.law_start_s + config.law_ramp_s)
        scene = build_scene(sc, robot_source(self.spec))  # the robot of the trials
        self.loop = layered_loop(self.spec, self.law, scene, force, config)
        self.n_steps = int(round(sc.duration_s / self.loop.h))
        self.planner = self.loop.mpc
        obs, failed = self._to_next_sample()
        assert not failed, "the robot failed before its first MPC sample"
        return obs, {"terrain_seed": terrain_seed}

    def _observe(self) -> np.ndarray:
        loop = self.loop
        _ref, x, _feet, _z = loop.sample_state(loop.k, loop.t_s)
        return self.planner.observe(loop.k, x)

    def _to_next_sample(self) -> tuple[np.ndarray | None, str]:
        """Run 1 ms steps until the next MPC sample is due (after its ``mj_step1``); returns
        its observation and '', the observation and 'time' at the episode's end, or None and
        the failure's reason."""
        loop = self.loop
        while True:
            if loop.step_index >= self.n_steps:  # time is up: the state, for bootstrapping
                loop.physics_begin()
                return self._observe(), "time"
            loop.physics_begin()
            if loop.mpc_due:
                return self._observe(), ""
            reason = self._finish_tick()
            if reason:
                return None, reason

    def _finish_tick(self) -> str:
        loop = self.loop
        loop.tick_end()
        if loop.touch[0] >= 0:
            return "a robot link touched the ground"
        if loop.data.warning.number[self._bad_qacc] > 0:
            return "simulation diverged"
        return ""

    def step(self, action: np.ndarray):
        loop = self.loop
        self.planner.pending_action = np.asarray(action, dtype=float)
        try:
            loop.mpc_begin()
        except MPCError:
            return self._end("MPC QP failed")
        reason = check_failure(loop, self.spec, loop.contact) or self._finish_tick()
        if reason:
            return self._end(reason)
        v_err = loop.x[3:5] - np.array([loop.sched.speed_mps, 0.0])
        reward = 1.0 - self.spec.rmpc.reward_velocity * float(
            v_err @ v_err / VELOCITY_BUDGET_MPS**2
        )
        obs, reason = self._to_next_sample()
        if reason == "time":  # the episode's time is up: truncated, not failed
            return obs, reward, False, True, {"t_s": loop.t_s}
        if reason:
            return self._end(reason)
        return obs, reward, False, False, {}

    def _end(self, reason: str):
        info = {"failure": reason, "t_s": self.loop.t_s}
        return np.zeros(OBS_DIM), -self.spec.rmpc.fall_penalty, True, False, info
