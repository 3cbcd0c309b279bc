"""The ``[rmpc]`` section: the RL-based robust MPC (controllers ``rmpc2``, ``rmpc3``), its
vertex network and how ``robustgait train-rmpc`` trains it (docs/design.md §8)."""

from __future__ import annotations

from typing import Annotated

from pydantic import Field, model_validator

from robustgait.spec.base import _Frozen

Vec6 = Annotated[list[float], Field(min_length=6, max_length=6)]
Vec21 = Annotated[list[float], Field(min_length=21, max_length=21)]


class RMPC(_Frozen):
    """The robust MPC over p learned vertices of an additive acceleration d = (a, alpha), and
    the training of the network that computes them.

    The network is fixed by the comparison it enters (two hidden layers of 128 ReLU units);
    everything the comparison leaves open is a field here.
    """

    hidden_units: tuple[int, int] = Field((128, 128), description="the MLP's hidden layers")
    d_max: Vec6 = Field(
        default=[20.0, 20.0, 10.0, 40.0, 40.0, 20.0],
        description="bound of every vertex entry: linear (m/s², world x, y, z) then angular "
        "(rad/s²) acceleration. Over the 44 ms horizon a constant 2 m/s² moves the plan's "
        "first force by only 1.6 N, so the bound is large: about the acceleration of a 50 N "
        "force times five",
    )
    obs_scale: Vec21 = Field(
        default=[0.1, 0.1, 0.05, 0.5, 0.5, 0.5, 0.2, 0.2, 0.5, 2.0, 2.0, 2.0,
                 1.0, 1.0, 10.0, 10.0, 10.0, 40.0, 40.0, 40.0, 1.0],  # fmt: skip
        description="divisors of the observation: state error (r, rdot, attitude, omega), "
        "phase (cos, sin), prediction error (linear, angular acceleration), speed",
    )
    seed: int = Field(0, ge=0, description="training seed; names the weights file")
    # --- training (robustgait train-rmpc) ---------------------------------------------------
    total_timesteps: int = Field(
        300_000, ge=1, description="MPC samples of experience (the RL steps) in all: 1 875 "
        "simulated s, about 20 min of one core at 250 steps/s (the shipped weights' budget)"
    )
    episode_s: float = Field(10.0, gt=0, description="simulated time of one episode (s)")
    n_envs: int = Field(
        1, ge=1, description="environments, one process each (>1: SubprocVecEnv); the shipped "
        "weights used 1 per training and ran two trainings at a time on the 2 cores"
    )
    n_steps: int = Field(2048, ge=8, description="PPO roll-out length per environment")
    batch_size: int = Field(256, ge=8, description="PPO minibatch")
    n_epochs: int = Field(5, ge=1, description="PPO epochs per roll-out")
    learning_rate: float = Field(3e-4, gt=0, description="Adam step of PPO")
    gamma: float = Field(0.995, gt=0, le=1, description="discount per MPC sample (6.25 ms)")
    initial_log_std: float = Field(
        -1.5, description="log standard deviation of the Gaussian policy at the start"
    )
    block_height_m: float = Field(
        0.0625, gt=0, description="block height of the training terrains (the calibrated "
        "height of Fig. 10 on this stack)"
    )
    terrain_length_m: float = Field(10.0, gt=0, description="length of a training terrain (m)")
    random_force_N: float = Field(
        0.0, ge=0, description="a random force of this size (the random_force scenario's "
        "process, 0.5 s correlation) during training; 0: none"
    )
    reward_velocity: float = Field(
        1.0, ge=0, description="per sample: alive bonus 1 minus this times (|v - v*| / 0.5)²"
    )
    fall_penalty: float = Field(100.0, ge=0, description="reward of the failing sample")
    checkpoint_every_steps: int = Field(
        8192, ge=1, description="write a checkpoint (and the learning curve) this often"
    )

    @model_validator(mode="after")
    def _checks(self) -> RMPC:
        if any(d <= 0 for d in self.d_max) or any(s <= 0 for s in self.obs_scale):
            raise ValueError("rmpc.d_max and rmpc.obs_scale must be > 0 entrywise")
        if self.batch_size > self.n_steps * self.n_envs:
            raise ValueError("rmpc.batch_size must be at most n_steps x n_envs")
        return self
