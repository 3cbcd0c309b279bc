"""The layered controller on the full-order A1 (paper §V-VI): trot, determinism, pushes,
force bookkeeping, bad input."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from pydantic import ValidationError

from robustgait.assemble import disturbance, layered_loop, loop_settings
from robustgait.control.robust_law import RobustLaw
from robustgait.plots.a1 import a1_plots
from robustgait.sim.layered import LayeredConfig, LayeredConfigError, LoopSettings
from robustgait.sim.video import VideoError, ViewerError, check_video_writer, open_viewer
from robustgait.spec import Scenario, SpecError, load_spec
from robustgait.validation.a1 import A1TrialError, build_scene, run_a1_trial
from robustgait.validation.metrics import force_transmission
from tests.conftest import PAPER_SPEC
from tests.reference.swing import swing_curve, swing_point

SPEED_RTOL = 0.10  # acceptance: mean forward speed within 10 % of the command
TROT_S = 3.0  # acceptance: a 3 s trot on flat ground
DETERMINISM_S = 1.0  # acceptance: same seed -> identical trajectory over ~1 s
LOG_RATE_MIN_HZ = 100.0  # acceptance: series logged at >= 100 Hz
SWING_ATOL = 1e-9  # closed-form quintic vs the general Bézier evaluation (seen 2e-11)
# Momentum balance m dv = (sum of foot forces + w) dt over a push, with the forces logged as
# interval means: the residual comes from non-foot contact-free trunk dynamics being exact and
# from the 1 ms explicit integration; 2 % of the impulse leaves room for round-off of the means.
IMPULSE_RTOL = 0.02
# force_start_s = 0: these tests check the force log itself, from t = 0 (no fair-start gate)
PUSH = dict(
    kind="push", axis="y", peak_N=30.0, start_s=1.0, end_s=2.0, duration_s=3.0, force_start_s=0.0
)


@pytest.fixture(scope="module")
def law(orbit, loop) -> RobustLaw:
    """The normal MPC (K = 0) on the template's orbit (conftest fixtures)."""
    return RobustLaw.zero(orbit.Z, loop.sched.contact_table())


@pytest.fixture(scope="module")
def flat_log(spec, law):
    return run_a1_trial(spec, spec.scenario("flat"), law, duration_s=TROT_S)


def test_flat_trot_keeps_speed_without_failure(spec, flat_log) -> None:
    a = flat_log.attrs
    assert a["survived"], a["failure_reason"]
    assert a["failure_reason"] == "" and math.isnan(a["failure_time_s"])
    v = spec.gait.speed_mps
    assert abs(a["mean_forward_speed_mps"] - v) <= SPEED_RTOL * v
    assert a["wbc_fallbacks"] == 0
    assert a["simulated_s"] == pytest.approx(TROT_S)
    t = flat_log.data["t"]
    assert 1.0 / np.median(np.diff(t)) >= LOG_RATE_MIN_HZ
    n = t.size
    for key, shape in {
        "base_pos": (3,),
        "base_quat": (4,),
        "base_vel": (3,),
        "base_omega": (3,),
        "com": (3,),
        "q_joint": (12,),
        "f_des": (4, 3),
        "f_real": (4, 3),
        "tau": (12,),
        "w": (3,),
        "contact": (4,),
    }.items():
        assert flat_log.data[key].shape == (n, *shape), key
    # The feet carry the robot's weight on average, and the scheduled stance legs do it.
    f_real = flat_log.data["f_real"]
    assert f_real[:, :, 2].sum(axis=1).mean() == pytest.approx(12.453 * 9.81, rel=0.05)
    assert a["contact_mismatch_fraction"] < 0.05
    for key in ("mpc_time_median_ms", "wbc_time_p99_ms", "real_time_factor"):
        assert a[key] > 0
    for key in ("physics", "mpc_qp", "mpc_other", "wbc_build", "wbc_solve", "logging"):
        assert a[f"time_us_per_ms_{key}"] > 0, key
    assert 0 < a["mpc_qp_time_median_us"] < a["mpc_sample_time_median_us"]
    assert np.all(np.isfinite(a["force_transmission"]))


def test_same_seed_same_trajectory(spec, law) -> None:
    sc = Scenario(
        kind="random_force", max_N=40.0, duration_s=DETERMINISM_S, seed=3, force_start_s=0.0
    )
    a = run_a1_trial(spec, sc, law)
    b = run_a1_trial(spec, sc, law)
    for key in ("com", "q_joint", "f_des", "f_real", "tau", "w"):
        np.testing.assert_array_equal(a.data[key], b.data[key], err_msg=key)
    c = run_a1_trial(spec, Scenario.model_validate({**sc.model_dump(), "seed": 4}), law)
    assert not np.array_equal(a.data["w"], c.data["w"])
    calls: list[float] = []
    quiet = run_a1_trial(
        spec, Scenario(kind="none", duration_s=DETERMINISM_S), law, progress=calls.append
    )
    assert not quiet.data["w"].any()
    assert calls == sorted(calls) and calls[-1] == 1.0


def test_push_survives_and_matches_force_log(spec, law) -> None:
    sc = Scenario(**PUSH)
    log = run_a1_trial(spec, sc, law)
    assert log.attrs["survived"], log.attrs["failure_reason"]
    d = log.data
    t, w = d["t"], d["w"]
    dt_rows = np.diff(t)  # row i holds the means over [t_i, t_{i+1})
    # The applied force is the scenario's half-sine: its impulse is 2/pi peak duration.
    impulse = float((w[:-1, 1] * dt_rows).sum())
    expected = 2.0 / math.pi * PUSH["peak_N"] * (PUSH["end_s"] - PUSH["start_s"])
    assert impulse == pytest.approx(expected, rel=IMPULSE_RTOL)
    push = disturbance(sc)
    inside = (t > PUSH["start_s"] + 0.05) & (t < PUSH["end_s"] - 0.05)
    np.testing.assert_allclose(w[inside, 1], [push(s)[1] for s in t[inside]], atol=0.5)
    # Lateral momentum balance of the whole robot: m dv_y = (sum_feet f_y + w_y) dt.
    mass = 12.453
    i0, i1 = np.searchsorted(t, [PUSH["start_s"] - 0.2, PUSH["end_s"] + 0.2])
    f_y = d["f_real"][:, :, 1].sum(axis=1) + w[:, 1]
    lhs = mass * (d["x_srb"][i1, 4] - d["x_srb"][i0, 4])
    rhs = float((f_y[i0:i1] * dt_rows[i0:i1]).sum())
    assert lhs == pytest.approx(rhs, abs=IMPULSE_RTOL * expected)
    # The push moves the robot sideways along +y while it lasts.
    assert d["com"][i1, 1] - d["com"][i0, 1] > 0.02


def test_disturbance_is_a_pure_force_at_the_com(spec, law) -> None:
    sc = Scenario(**PUSH)
    loop = layered_loop(
        spec, law, build_scene(sc), lambda _t: np.array([3.0, -40.0, 7.0])
    )
    loop.tick_begin()
    loop._disturb(0.0)
    m, d = loop.model, loop.data
    trunk = loop.meas.trunk
    applied = np.zeros(m.nv)
    xf = d.xfrc_applied[trunk]
    mujoco.mj_applyFT(m, d, xf[0:3].copy(), xf[3:6].copy(), d.xipos[trunk].copy(), trunk, applied)
    pure = np.zeros(m.nv)
    com = d.subtree_com[trunk].copy()
    mujoco.mj_applyFT(m, d, xf[0:3].copy(), np.zeros(3), com, trunk, pure)
    np.testing.assert_allclose(applied, pure, atol=1e-12)


def test_swing_point_is_the_swing_curve() -> None:
    rng = np.random.default_rng(0)
    out = np.zeros((3, 3))
    for _ in range(200):
        p0, p1 = rng.normal(size=3), rng.normal(size=3)
        s, T = rng.uniform(-0.2, 1.2), rng.uniform(0.1, 0.3)
        ref = swing_curve(p0, p1, 0.08, s, T)
        swing_point(p0, p1, 0.08, s, T, out)
        np.testing.assert_allclose(out, [ref.pos, ref.vel, ref.acc], atol=SWING_ATOL)


def test_force_transmission_recovers_a_known_slope() -> None:
    rng = np.random.default_rng(1)
    n, M = 600, 60
    pattern = rng.normal(50.0, 10.0, (M, 4, 3))
    dev = rng.normal(0.0, 5.0, (n, 4, 3))
    f_des = pattern[np.arange(n) % M] + dev
    f_real = pattern[np.arange(n) % M] + 0.3 * dev  # the pattern passes, deviations at 0.3
    stance = np.ones((n, 4), dtype=bool)
    tr = force_transmission(f_des, f_real, stance, M)
    for axis in "xyz":
        assert tr[f"detrended_{axis}"] == pytest.approx(0.3, abs=1e-9)
        assert tr[f"raw_{axis}"] > 0.3  # the gait's own pattern inflates the raw slope


def test_a1_plots_write_pngs(tmp_path, flat_log) -> None:
    paths = a1_plots({"normal": flat_log.to_group()}, tmp_path, "flat")
    assert [p.name for p in paths] == ["a1-flat-states.png", "a1-flat-forces.png"]
    assert all(p.stat().st_size > 0 for p in paths)


# ----------------------------------------------------------------------- bad input
def test_unknown_scenario_is_a_spec_error(spec) -> None:
    with pytest.raises(SpecError, match="unknown scenario 'nope'"):
        spec.scenario("nope")


@pytest.mark.parametrize(
    ("fields", "word"),
    [
        (dict(kind="none", payload_kg=-1.0), "payload_kg"),
        (dict(kind="none", terrain=True, terrain_length_m=0.0), "terrain_length_m"),
        (dict(kind="push", peak_N=10.0, start_s=3.0, end_s=2.0), "push starts"),
    ],
)
def test_bad_scenarios_are_refused(fields, word: str) -> None:
    with pytest.raises(ValidationError, match=word) as info:
        Scenario(**fields)
    assert info.value.error_count() == 1  # one readable error, for the one bad field


def test_bad_trial_arguments(spec, law, tmp_path, monkeypatch) -> None:
    flat = spec.scenario("flat")
    with pytest.raises(A1TrialError, match="duration_s"):
        run_a1_trial(spec, flat, law, duration_s=0.0)
    short = RobustLaw.zero(law.Z_star[:31], law.contact[:30])
    with pytest.raises(LayeredConfigError, match="period 30"):
        run_a1_trial(spec, flat, short, duration_s=0.1)
    with pytest.raises(LayeredConfigError, match="base_target"):
        LayeredConfig(base_target="nowhere")  # type: ignore[arg-type]
    with pytest.raises(VideoError, match=r"\.mp4"):
        check_video_writer(tmp_path / "run.avi")
    with pytest.raises(VideoError, match="does not exist"):
        check_video_writer(tmp_path / "missing" / "run.mp4")
    monkeypatch.setattr("robustgait.sim.video._writer_kind", lambda: None)
    with pytest.raises(VideoError, match="imageio") as info:
        run_a1_trial(spec, flat, law, video=tmp_path / "run.mp4", duration_s=0.1)
    assert "\n" not in str(info.value)
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(ViewerError, match="no display") as info:
        open_viewer(build_scene(flat), mujoco.MjData(build_scene(flat)))
    assert "\n" not in str(info.value)


class _FrameSink:
    """Stands in for the mp4 writer (no imageio or ffmpeg on the CI machine)."""

    frames: list[np.ndarray] = []

    def __init__(self, path, kind, width, height) -> None:
        type(self).frames = []
        self.size = (height, width)

    def write(self, frame: np.ndarray) -> None:
        type(self).frames.append(frame)

    def close(self) -> None:
        pass


VIDEO_S = 0.2  # 7 frames at 30 fps (t = 0, 1/30, ..., 0.2)


def test_video_renders_frames_offscreen(spec, law, tmp_path, monkeypatch) -> None:
    import robustgait.sim.video as video

    monkeypatch.setattr(video, "_writer_kind", lambda: "ffmpeg")
    monkeypatch.setattr(video, "_Sink", _FrameSink)
    try:
        log = run_a1_trial(
            spec, spec.scenario("flat"), law, video=tmp_path / "run.mp4", duration_s=VIDEO_S
        )
    except VideoError as exc:  # no EGL on this machine: nothing to test
        pytest.skip(str(exc))
    assert log.attrs["survived"]
    frames = _FrameSink.frames
    assert len(frames) == math.floor(VIDEO_S * video.FPS + 1e-9) + 1  # t = 0 included
    assert frames[0].shape == (video.HEIGHT, video.WIDTH, 3) and frames[0].dtype == np.uint8
    assert frames[0].std() > 0  # not a blank image


def test_diagnostics_off_skips_the_probe_and_qacc(spec, law) -> None:
    on = layered_loop(
        spec, law, build_scene(spec.scenario("flat")), config=LayeredConfig()
    )
    off = layered_loop(
        spec, law, build_scene(spec.scenario("flat")), config=LayeredConfig(diagnostics=False)
    )
    for _ in range(200):
        on.tick()
        off.tick()
    assert len(on.stats.probe_slopes) == 2 and off.probe is None and not off.stats.probe_slopes
    assert on.last_wbc.qacc.shape == (18,) and math.isfinite(on.last_wbc.noslip_residual)
    assert off.last_wbc.qacc is None and math.isnan(off.last_wbc.noslip_residual)
    np.testing.assert_array_equal(on.data.qpos, off.data.qpos)
    t = off.stats.timer
    assert len(t.mpc_qp_s) == off.k and len(t.wbc_s) == 200 and t.totals()["physics"] > 0


def test_measured_foot_forces_are_the_contact_sum(spec, law) -> None:
    """SRBMeasure.foot_forces (vectorized) against tests.reference.contacts.foot_forces_world."""
    from tests.reference.contacts import foot_forces_world

    loop = layered_loop(
        spec, law, build_scene(spec.scenario("flat")), config=LayeredConfig()
    )
    for _ in range(300):
        loop.tick()
        np.testing.assert_allclose(loop.f_real, foot_forces_world(loop.model, loop.data), atol=1e-9)
    assert loop.f_real[:, 2].sum() > 50.0


# ----------------------------------------------------------------------- re-anchoring switch
REANCHOR_TICKS = 200  # past the second touchdown (MPC sample M / 2 = 30 at 187.5 ms)


def test_removed_reanchor_xy_names_its_replacement() -> None:
    with pytest.raises(SpecError) as info:
        load_spec(PAPER_SPEC, overrides=["validate.reanchor_xy=true"])
    msg = str(info.value)
    assert "reanchor_xy was removed" in msg and "mpc.position_reference = 'touchdown'" in msg
    assert "\n" not in msg and "extra" not in msg.lower()


@pytest.mark.parametrize(
    ("mode", "mpc_reanchored", "at_touchdown"),
    [("absolute", False, False), ("reanchored", True, False), ("touchdown", False, True)],
)
def test_position_reference_is_the_one_reanchoring_switch(
    law, mode, mpc_reanchored, at_touchdown
) -> None:
    """One switch: ``reanchored`` re-anchors the MPC (both plants), ``touchdown`` the A1 loop's
    reference at every touchdown with the MPC absolute; ``absolute`` neither."""
    spec = load_spec(PAPER_SPEC, overrides=[f"mpc.position_reference={mode}"])
    assert loop_settings(spec) == LoopSettings(
        reanchor_at_touchdown=at_touchdown, swing_apex_m=spec.wbc.swing_apex_m
    )
    loop = layered_loop(
        spec, law, build_scene(spec.scenario("flat")), config=LayeredConfig(diagnostics=False)
    )
    assert loop.mpc.reanchored is mpc_reanchored
    for _ in range(REANCHOR_TICKS):
        loop.tick()
    # sample k runs at the first 1 ms step at or after k dt
    second_touchdown_s = loop.sched.half * loop.dt
    if at_touchdown:
        assert second_touchdown_s <= loop.t_ref_s < second_touchdown_s + loop.h
    else:
        assert loop.t_ref_s == 0.0
    moved = not np.array_equal(loop.ref_xy, loop.ref0_xy)
    assert moved is at_touchdown


def test_loop_settings_refuse_a_bad_feedback() -> None:
    with pytest.raises(LayeredConfigError, match="feedback"):
        LoopSettings(feedback="somewhere")  # type: ignore[arg-type]


def test_video_frames_take_the_requested_size(spec, law, tmp_path, monkeypatch) -> None:
    """--video-size 1600x900: beyond the model's 1280 x 720 offscreen buffer, which grows."""
    import robustgait.sim.video as video

    monkeypatch.setattr(video, "_writer_kind", lambda: "ffmpeg")
    monkeypatch.setattr(video, "_Sink", _FrameSink)
    _FrameSink.frames = []
    try:
        run_a1_trial(spec, spec.scenario("flat"), law, video=tmp_path / "run.mp4",
                     video_size=(1600, 900), duration_s=0.05)  # fmt: skip
    except VideoError as exc:  # no EGL on this machine: nothing to test
        pytest.skip(str(exc))
    assert _FrameSink.frames and _FrameSink.frames[0].shape == (900, 1600, 3)
