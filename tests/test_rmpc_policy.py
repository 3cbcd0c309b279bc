"""The RL-based robust MPC's network, observation, environment, weights artifact and training.

* numpy inference equals the training library's deterministic action to 1e-6;
* the prediction-error observation measures an additive acceleration exactly;
* the environment's observations and the deployed planner's are the same (a run driven by the
  environment with the network's actions is the deployed run, sample for sample);
* the weights artifact is refused when its spec or schema version does not match, or missing;
* the training command (seconds of it): an artifact, a learning curve, and a resume.
"""

from __future__ import annotations

import dataclasses
import json
import re
import shutil
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from typer.testing import CliRunner

from robustgait import artifacts
from robustgait.artifacts import ArtifactError, write_artifact
from robustgait.assemble import convex_mpc, layered_config, layered_loop
from robustgait.cli import app
from robustgait.control.mpc import N_PER_STEP
from robustgait.control.rmpc import D_DIM, RobustMPC
from robustgait.control.robust_law import RobustLaw
from robustgait.control.vertex_policy import OBS_DIM, LearnedRMPC, VertexNetwork
from robustgait.model.srb import NX, A_op, d_op
from robustgait.pipeline import read_upstream, rmpc_path
from robustgait.spec import load_spec
from robustgait.validation.laws import laws_from_artifacts, weights_group
from tests.conftest import PAPER_SPEC


def _random_net(spec, p, x_star, scale=0.05, seed=0) -> VertexNetwork:
    r = spec.rmpc
    rng = np.random.default_rng(seed)
    zero = VertexNetwork.zero(p, r.d_max, r.obs_scale, x_star)
    W = tuple(scale * rng.standard_normal(w.shape) for w in zero.weights)
    b = tuple(scale * rng.standard_normal(v.shape) for v in zero.biases)
    return dataclasses.replace(zero, weights=W, biases=b)


class _Spaces(gym.Env):
    """An environment with the RMPC's spaces only: enough to build the PPO model."""

    def __init__(self, p: int) -> None:
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (OBS_DIM,), dtype=np.float64)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (D_DIM * p,), dtype=np.float64)

    def reset(self, *, seed=None, options=None):
        return np.zeros(OBS_DIM), {}

    def step(self, action):
        return np.zeros(OBS_DIM), 0.0, True, False, {}


@pytest.mark.parametrize("p", [2, 3])
def test_numpy_inference_is_the_training_library_action(orbit, p) -> None:
    import torch

    from robustgait.learning.train import make_model, network_of

    spec = load_spec(PAPER_SPEC)
    model = make_model(spec, _Spaces(p), seed=0)
    with torch.no_grad():  # move the weights off their near-zero start: outputs of order one
        torch.manual_seed(0)
        for prm in model.policy.parameters():
            prm.add_(0.08 * torch.randn_like(prm))
    net = network_of(model, spec, orbit.Z[:, :NX], p)
    assert [w.shape for w in net.weights] == [(128, OBS_DIM), (128, 128), (D_DIM * p, 128)]
    obs = np.random.default_rng(1).standard_normal((200, OBS_DIM))
    ours = np.array([net.action(o) for o in obs])
    # the library's own predict (it computes in float32)
    theirs, _ = model.predict(obs, deterministic=True)
    np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-6)
    assert np.abs(ours).max() == 1.0 and np.mean(np.abs(ours) < 1) > 0.5  # clipped and not
    # the library's modules in float64: the same function, to rounding
    pol = model.policy.double()
    with torch.no_grad():
        latent = pol.mlp_extractor.forward_actor(torch.as_tensor(obs))
        mean = pol.action_net(latent).clamp(-1.0, 1.0).numpy()
    np.testing.assert_allclose(ours, mean, rtol=0, atol=1e-12)
    v = net.vertices(ours[0])
    np.testing.assert_allclose(v, ours[0].reshape(p, D_DIM) * np.asarray(spec.rmpc.d_max))


def test_prediction_error_measures_an_additive_acceleration(orbit) -> None:
    spec = load_spec(PAPER_SPEC)
    mpc = convex_mpc(spec)
    net = VertexNetwork.zero(2, spec.rmpc.d_max, spec.rmpc.obs_scale, orbit.Z[:, :NX])
    planner = LearnedRMPC(RobustMPC(mpc, 2), net)
    k = 7
    x, st = orbit.Z[k, :NX].copy(), orbit.Z[k, NX:].reshape(2, 2)
    sol = planner.solve(k, x, st)
    np.testing.assert_allclose(sol.u0, mpc.solve(k, x, st).u0, atol=1e-9)  # zero network
    data = mpc.build(k, x, st)
    d_true = np.array([0.7, -1.2, 0.3, 2.0, -0.5, 1.5])
    u0 = sol.U[:N_PER_STEP]
    x_next = A_op(mpc.dt) @ x + d_op(mpc.params, mpc.dt) + data.Su[:NX, :N_PER_STEP] @ u0
    x_next[3:6] += mpc.dt * d_true[0:3]
    x_next[9:12] += mpc.dt * d_true[3:6]
    obs = planner.observe(k + 1, x_next)
    scale = np.asarray(spec.rmpc.obs_scale)
    np.testing.assert_allclose((obs * scale)[14:20], d_true, rtol=0, atol=1e-9)
    np.testing.assert_allclose((obs * scale)[:NX], x_next - orbit.Z[k + 1, :NX], atol=1e-12)


def test_environment_observes_what_the_deployed_planner_does(orbit) -> None:
    from robustgait.learning.env import RMPCEnv, training_scenario
    from robustgait.validation.a1 import build_scene

    spec = load_spec(PAPER_SPEC, overrides=["rmpc.episode_s=0.4", "rmpc.terrain_length_m=3"])
    M = spec.gait.period_samples
    Z, contact = orbit.Z, np.array([orbit_contact(spec, k) for k in range(M)])
    env = RMPCEnv(spec, Z, contact, 3)
    net = _random_net(spec, 3, Z[:, :NX], scale=0.05)
    obs, info = env.reset(seed=3)
    actions, observed = [], [obs]
    done = False
    while not done:
        a = net.action(obs)
        actions.append(a)
        obs, _r, term, trunc, _i = env.step(a)
        done = term or trunc
        observed.append(obs)
    assert len(actions) > 50 and not term
    # the deployed controller on the same terrain: the network inside the planner
    law = dataclasses.replace(RobustLaw.zero(Z, contact), rmpc=net)
    sc = training_scenario(spec, info["terrain_seed"])
    loop = layered_loop(spec, law, build_scene(sc), None, layered_config(spec))
    seen = []
    while loop.k < len(actions):
        loop.tick_begin()
        if loop.mpc_ran:
            seen.append(loop.mpc.last_vertices.copy())
        loop.tick_end()
    np.testing.assert_allclose(np.array(seen), [net.vertices(a) for a in actions], atol=1e-9)


def orbit_contact(spec, k):
    from robustgait.assemble import trot_schedule

    return trot_schedule(spec).contact(k)


def test_weights_artifact_is_checked(tmp_path, orbit, monkeypatch) -> None:
    spec = load_spec(PAPER_SPEC)
    net = _random_net(spec, 3, orbit.Z[:, :NX])
    path = write_artifact(rmpc_path(tmp_path, 3, 0), "rmpc", spec, weights_group(net, {"seed": 0}))
    art = read_upstream(spec, tmp_path, ("rmpc3",))["rmpc3"]
    gait = {"gait": _Gait(orbit.Z, spec)}
    law = laws_from_artifacts(spec, {**gait, "rmpc3": art}, ("rmpc3",))["rmpc3"]
    assert law.rmpc.digest() == net.digest() and law.name == "rmpc3"
    with pytest.raises(ArtifactError, match="rmpc2.*train-rmpc"):
        read_upstream(spec, tmp_path, ("rmpc2",))  # missing
    other = load_spec(PAPER_SPEC, overrides=["rmpc.d_max=[1, 1, 1, 1, 1, 1]"])
    with pytest.raises(ArtifactError, match=r"different spec \(it differs in rmpc.d_max\).*"
                       r"`robustgait train-rmpc \S+ --vertices 3 --seed 0`$"):
        read_upstream(other, tmp_path, ("rmpc3",))
    wbc = load_spec(PAPER_SPEC, overrides=["wbc.gamma_f=1e6"])  # trained with another WBC
    with pytest.raises(ArtifactError, match=r"differs in wbc.gamma_f\)"):
        read_upstream(wbc, tmp_path, ("rmpc3",))
    # a validate setting does not touch the network's hash, nor does the A1's logging switch
    # (campaigns pass --set a1.diagnostics=false); another A1 setting does
    read_upstream(load_spec(PAPER_SPEC, overrides=["validate.v_max_N=30"]), tmp_path, ("rmpc3",))
    read_upstream(load_spec(PAPER_SPEC, overrides=["a1.diagnostics=false"]), tmp_path, ("rmpc3",))
    both = load_spec(PAPER_SPEC, overrides=["a1.law_start_s=1.5", "a1.diagnostics=false"])
    with pytest.raises(ArtifactError, match=r"differs in a1.law_start_s\)"):
        read_upstream(both, tmp_path, ("rmpc3",))
    monkeypatch.setitem(artifacts.SCHEMA_VERSIONS, "rmpc", 99)
    with pytest.raises(ArtifactError, match="schema version"):
        read_upstream(spec, tmp_path, ("rmpc3",))
    assert path.is_file()


def test_orbit_mean_ablation_holds_the_networks_orbit_vertex_set(tmp_path, orbit) -> None:
    """validate.rmpc_vertices = "orbit_mean": the network's mean action over the deployed
    planner's own observations on the orbit (x = x*_k, no prediction yet), at every sample."""
    spec = load_spec(PAPER_SPEC)
    net = _random_net(spec, 2, orbit.Z[:, :NX], scale=0.3, seed=4)
    planner = LearnedRMPC(RobustMPC(convex_mpc(spec), 2), net)
    M = spec.gait.period_samples
    want = np.mean([net.action(planner.observe(k, orbit.Z[k, :NX])) for k in range(M)], axis=0)
    assert np.abs(want).max() > 0.05  # a set that is not the normal MPC's
    const = net.orbit_mean(spec.gait.speed_mps)
    rng = np.random.default_rng(1)
    for obs in rng.standard_normal((5, OBS_DIM)):  # any state: the same set
        np.testing.assert_allclose(const.action(obs), want, rtol=0, atol=1e-12)
    assert const.digest() != net.digest()  # its campaign records are its own
    # a validate field: the weights artifact stays current, the law holds the constant set
    write_artifact(rmpc_path(tmp_path, 2, 0), "rmpc", spec, weights_group(net, {"seed": 0}))
    ablate = load_spec(PAPER_SPEC, overrides=["validate.rmpc_vertices=orbit_mean"])
    arts = {"gait": _Gait(orbit.Z, spec), **read_upstream(ablate, tmp_path, ("rmpc2",))}
    law = laws_from_artifacts(ablate, arts, ("rmpc2",))["rmpc2"]
    assert law.rmpc.digest() == const.digest()
    with pytest.raises(ValueError, match="rmpc_vertices"):
        load_spec(PAPER_SPEC, overrides=["validate.rmpc_vertices=mean"])


class _Gait:
    """The two datasets of gait.h5 that the laws read."""

    def __init__(self, Z, spec) -> None:
        M = spec.gait.period_samples
        self.d = {"z_aug": Z, "contact": np.array([orbit_contact(spec, k) for k in range(M)])}

    def __getitem__(self, name):
        return self.d[name]


def test_training_smoke_writes_weights_and_resumes(pipeline, tmp_path) -> None:
    out = tmp_path / "art"
    # the upstream artifacts only: other tests leave campaigns of other specs in validate/
    shutil.copytree(pipeline, out, ignore=shutil.ignore_patterns("validate"))
    sets = [
        "--set", "rmpc.n_envs=1", "--set", "rmpc.n_steps=64", "--set", "rmpc.batch_size=32",
        "--set", "rmpc.episode_s=0.25", "--set", "rmpc.terrain_length_m=3",
        "--set", "rmpc.checkpoint_every_steps=64",
    ]  # fmt: skip
    args = ["train-rmpc", str(PAPER_SPEC), "--vertices", "2", "--seed", "5", "--out", str(out)]
    r = CliRunner().invoke(app, [*args, *sets, "--set", "rmpc.total_timesteps=128"])
    assert r.exit_code == 0, r.output
    assert (out / "rmpc2-seed5.h5").is_file() and (out / "rmpc2-seed5.png").is_file()
    assert (out / "rmpc2-seed5" / "checkpoint.zip").is_file()
    spec = load_spec(PAPER_SPEC, overrides=[s for s in sets if s != "--set"]
                     + ["rmpc.total_timesteps=128", "rmpc.seed=5"])  # fmt: skip
    art = read_upstream(spec, out, ("rmpc2",))["rmpc2"]
    assert art.attrs["p"] == 2 and art.attrs["seed"] == 5
    assert art["curve_steps"].size >= 1 and art["W0"].shape == (128, OBS_DIM)
    # a longer budget resumes from the checkpoint (its step count goes on, not from zero);
    # PPO ends its last 64-step rollout at 192, past the budget of 160: one line for that end
    r = CliRunner().invoke(app, [*args, *sets, "--set", "rmpc.total_timesteps=160"])
    assert r.exit_code == 0, r.output
    counts = [int(m) for m in re.findall(r"train rmpc2: (\d+)/160", r.output)]
    assert counts and min(counts) > 128, r.output  # it went on from the checkpoint's 128
    assert sum(c >= 160 for c in counts) == 1, r.output
    budget = json.loads(artifacts.load(out / "rmpc2-seed5.h5").attrs["budget_json"])
    assert budget["timesteps"] == 192
    # a checkpoint of other settings is refused, not resumed
    r = CliRunner().invoke(app, [*args, *sets, "--set", "rmpc.total_timesteps=256",
                                 "--set", "rmpc.gamma=0.9"])  # fmt: skip
    assert r.exit_code != 0 and "checkpoint of a different spec" in r.output, r.output
    assert budget == json.loads(artifacts.load(out / "rmpc2-seed5.h5").attrs["budget_json"])


def test_train_rmpc_refuses_other_vertex_counts(tmp_path) -> None:
    r = CliRunner().invoke(app, ["train-rmpc", str(PAPER_SPEC), "--vertices", "4"])
    assert r.exit_code == 2 and "2 or 3" in r.output


def test_a1_campaign_runs_the_rmpc_and_reruns_it_for_new_weights(pipeline, tmp_path) -> None:
    """The learned RMPC in a campaign: its records carry the network's digest, the artifact
    lists the weights file as an input, and a retrained network's records run again while the
    normal MPC's are kept."""
    out = tmp_path / "art"
    # the upstream artifacts only: other tests leave campaigns of other specs in validate/
    shutil.copytree(pipeline, out, ignore=shutil.ignore_patterns("validate"))
    spec = load_spec(PAPER_SPEC)
    Z = artifacts.load(out / "gait.h5")["z_aug"]
    args = ["validate", str(PAPER_SPEC), "--out", str(out), "--plant", "a1", "--scenario",
            "terrain", "--trials", "1", "--controller", "normal,rmpc2", "--workers", "1",
            "--set", "scenarios.terrain.terrain_length_m=0.5"]  # fmt: skip
    nets = [_random_net(spec, 2, Z[:, :NX], scale=0.05, seed=s) for s in (0, 1)]
    seen = []
    for net in nets:
        write_artifact(rmpc_path(out, 2, 0), "rmpc", spec, weights_group(net, {"seed": 0}))
        r = CliRunner().invoke(app, args)
        assert r.exit_code == 0, r.output
        path = out / "validate" / "a1-terrain-trials.h5"
        art = artifacts.load(path)
        inputs = [Path(i["path"]).name for i in json.loads(art.attrs["inputs_json"])]
        assert "rmpc2-seed0.h5" in inputs
        recs = {p.name: json.loads(p.read_text()) for p in (path.with_suffix("") / "records")
                .glob("*.json")}  # fmt: skip
        rm = [v for v in recs.values() if v["controller"] == "rmpc2"]
        assert len(rm) == 1 and rm[0]["weights"] == net.digest()
        seen.append({v["controller"]: v["wall_s"] for v in recs.values()})
    assert seen[0]["normal"] == seen[1]["normal"]  # kept, not rerun
    assert seen[0]["rmpc2"] != seen[1]["rmpc2"]  # the new network's trial ran
