"""Training the vertex network by PPO (stable-baselines3) on the A1 loop (:mod:`.env`).

The policy is SB3's Gaussian MLP policy with the comparison's network: two hidden layers of
128 ReLU units for the mean (and, separately, for the value), the mean's output layer
initialized at 0.01 of an orthogonal matrix, so training starts at vertices near zero: the
normal MPC. ``rmpc.n_envs`` environments run in their own processes (``SubprocVecEnv``: the
machine's process pool), each episode on a new random terrain.

Resumable: every ``rmpc.checkpoint_every_steps`` the model is saved atomically (a temporary
file, then renamed) into ``<out>/rmpc<p>-seed<s>/checkpoint.zip`` with the learning curve
(``curve.json``, ``curve.png``); a rerun of the same command loads the checkpoint and goes on
from its step count, so a ``kill -9`` loses at most the steps since the last checkpoint.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from robustgait.artifacts import ArtifactError
from robustgait.control.vertex_policy import VertexNetwork
from robustgait.files import write_text_atomic
from robustgait.spec import GaitSpec


@dataclass
class Curve:
    """The learning curve: per finished episode, the step count at its end, its return,
    its simulated length and whether it failed."""

    steps: list[int] = field(default_factory=list)
    returns: list[float] = field(default_factory=list)
    lengths_s: list[float] = field(default_factory=list)
    failed: list[bool] = field(default_factory=list)
    wall_s: float = 0.0

    def to_json(self) -> str:
        return json.dumps(self.__dict__)

    @classmethod
    def read(cls, path: Path) -> Curve:
        try:
            return cls(**json.loads(Path(path).read_text()))
        except (OSError, ValueError, TypeError):
            return cls()


def network_of(model, spec: GaitSpec, x_star: np.ndarray, p: int) -> VertexNetwork:
    """The deterministic policy of an SB3 PPO model as a numpy :class:`VertexNetwork`."""
    import torch

    pol = model.policy
    layers = [m for m in pol.mlp_extractor.policy_net if isinstance(m, torch.nn.Linear)]
    layers.append(pol.action_net)
    W = tuple(lay.weight.detach().cpu().double().numpy().copy() for lay in layers)
    b = tuple(lay.bias.detach().cpu().double().numpy().copy() for lay in layers)
    r = spec.rmpc
    return VertexNetwork(W, b, np.asarray(r.d_max, dtype=float),
                         np.asarray(r.obs_scale, dtype=float), np.asarray(x_star), p)  # fmt: skip


def make_model(spec: GaitSpec, env, seed: int):
    """A fresh PPO model of the ``[rmpc]`` settings on ``env``."""
    import torch
    from stable_baselines3 import PPO

    r = spec.rmpc
    h = list(r.hidden_units)
    return PPO(
        "MlpPolicy",
        env,
        learning_rate=r.learning_rate,
        n_steps=r.n_steps,
        batch_size=r.batch_size,
        n_epochs=r.n_epochs,
        gamma=r.gamma,
        seed=seed,
        device="cpu",
        verbose=0,
        policy_kwargs={
            "net_arch": {"pi": h, "vf": h},
            "activation_fn": torch.nn.ReLU,
            "log_std_init": r.initial_log_std,
        },
    )


def train(
    spec: GaitSpec,
    Z: np.ndarray,
    contact: np.ndarray,
    p: int,
    folder: Path,
    progress: Callable[[int, int, Curve], None] = lambda *_a: None,
    plot: Callable[[Curve, Path], None] = lambda *_a: None,
    key: str = "",
) -> tuple[VertexNetwork, Curve, dict]:
    """Train (or resume) the network for ``p`` vertices; returns it, the curve and the
    budget actually spent (steps, simulated s, wall s, workers).

    ``key`` names everything the training depends on but its length (the caller's hash of
    the spec): a checkpoint written under another key is refused, not resumed."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    from robustgait.learning.env import RMPCEnv

    torch.set_num_threads(1)
    r = spec.rmpc
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    ckpt, curve_path, key_path = folder / "checkpoint.zip", folder / "curve.json", folder / "key"
    if key and ckpt.is_file() and key_path.is_file() and key_path.read_text() != key:
        raise ArtifactError(
            f"{folder}: checkpoint of a different spec (its [rmpc] settings, gait, MPC or WBC "
            "changed); delete the folder to train afresh, or train with the spec it was made by"
        )

    def make(i: int):
        def thunk():
            env = Monitor(RMPCEnv(spec, Z, contact, p))
            env.reset(seed=r.seed * 1000 + i)
            return env

        return thunk

    fns = [make(i) for i in range(r.n_envs)]
    venv = SubprocVecEnv(fns) if r.n_envs > 1 else DummyVecEnv(fns)
    curve = Curve.read(curve_path) if ckpt.is_file() else Curve()
    if ckpt.is_file():
        model = PPO.load(ckpt, env=venv, device="cpu")
    else:
        model = make_model(spec, venv, r.seed)
    done0 = int(model.num_timesteps)
    wall0 = time.perf_counter() - curve.wall_s

    class Tracker(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.next_ckpt = (done0 // r.checkpoint_every_steps + 1) * r.checkpoint_every_steps

        def _on_step(self) -> bool:
            for info in self.locals.get("infos", []):
                ep = info.get("episode")
                if ep is not None:
                    curve.steps.append(int(self.num_timesteps))
                    curve.returns.append(float(ep["r"]))
                    curve.lengths_s.append(float(ep["l"]) * spec.gait.dt_s)
                    curve.failed.append("failure" in info)
            if self.num_timesteps >= self.next_ckpt:
                self.next_ckpt += r.checkpoint_every_steps
                save()
            progress(int(self.num_timesteps), r.total_timesteps, curve)
            return True

    def save() -> None:
        curve.wall_s = time.perf_counter() - wall0
        tmp = folder / f".checkpoint-{os.getpid()}.zip"
        model.save(tmp)
        os.replace(tmp, ckpt)
        write_text_atomic(curve_path, curve.to_json())
        if key:
            write_text_atomic(key_path, key)
        plot(curve, folder / "curve.png")

    remaining = r.total_timesteps - done0
    try:
        if remaining > 0:
            model.learn(remaining, callback=Tracker(), reset_num_timesteps=False)
            save()
    finally:
        venv.close()
    x_star = Z[:, :12]
    budget = {
        "algorithm": "PPO (stable-baselines3)",
        "timesteps": int(model.num_timesteps),
        "simulated_s": float(model.num_timesteps * spec.gait.dt_s),
        "wall_s": float(curve.wall_s),
        "workers": int(r.n_envs),
        "episodes": len(curve.returns),
    }
    return network_of(model, spec, x_star, p), curve, budget
