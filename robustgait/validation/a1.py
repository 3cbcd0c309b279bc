"""Validation on the full-order A1 in MuJoCo: the layered controller of paper §V (Fig. 1, eq.
31-33) with the robust law of eq. (22) against the normal MPC (paper §VI-B, Fig. 6-8, 11).

One trial builds the scene of the scenario (flat ground or seeded blocks, optional payload),
runs :class:`~robustgait.sim.layered.LayeredLoop` for the scenario's duration with the
scenario's force on the COM, and stops at the first failure:

* a robot geom other than a foot touches the ground (the paper's criterion: a knee-to-toe link
  or the trunk; ``SRBMeasure.ground_touches``: real contacts only, beyond a documented
  penetration, none near a foot, trap 28). On the block terrain a calf brushing
  a block is counted (``calf_block_contact_steps``) but ends the trial only with
  ``LayeredConfig.calf_on_block_fails``: with the knees pointing backward, a foot landing a
  few centimetres past a block's edge lays its calf on the edge without any loss of balance;
  a calf on the floor and the trunk, a hip or a thigh on anything still fail;
* the spec's ``failure`` limits: roll or pitch beyond ``max_tilt_rad``, COM height outside
  ``[com_height_min_m, com_height_max_m]``, a stance foot farther than ``max_leg_reach_m`` from
  its hip (abduction joint);
* the MPC QP fails (a failure with the solver's reason, never an exception) or the simulation
  diverges (MuJoCo's bad-acceleration warning).

The log is recorded at every MPC sample (160 Hz); forces and torques are means over the 6 or 7
WBC steps the sample's f_des was held.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from pathlib import Path

import mujoco
import numpy as np

from robustgait.assemble import disturbance, layered_config, layered_loop
from robustgait.control.mpc import MPCError
from robustgait.control.robust_law import RobustLaw
from robustgait.errors import UserError
from robustgait.model.a1_names import JOINT_NAMES, LEGS
from robustgait.sim.a1 import Payload, load_scene
from robustgait.sim.layered import LayeredConfig, LayeredLoop
from robustgait.sim.robot.canonical import RobotSource
from robustgait.sim.terrain import BlockTerrain
from robustgait.sim.timing import LoopTimer
from robustgait.spec import GaitSpec, Scenario
from robustgait.validation.a1_log import Recorder, assemble_log
from robustgait.validation.robot import robot_source
from robustgait.validation.trial import Outcome, TrialLog, tilt_reason

__all__ = ["A1TrialError", "build_scene", "check_failure", "measured_orbit", "run_a1_trial"]

PROGRESS_EVERY_S = 0.5  # progress callback period in simulated time


class A1TrialError(UserError, ValueError):
    """A trial request that cannot run (the message names the argument and the fix)."""


def build_scene(
    scenario: Scenario, model: RobotSource | str | Path | None = None
) -> mujoco.MjModel:
    """The MuJoCo scene of a scenario (flat or seeded blocks, optional payload) on our A1
    (``model`` None) or on another quadruped MJCF (a spec's robot:
    :func:`robustgait.validation.robot.robot_source`; :func:`robustgait.sim.a1.load_scene`)."""
    sc = scenario
    terrain = (
        BlockTerrain(sc.terrain_length_m, block_height_m=sc.terrain_block_height_m, seed=sc.seed)
        if sc.terrain
        else None
    )
    payload = Payload(mass_kg=sc.payload_kg) if sc.payload_kg > 0 else None
    return load_scene(model, terrain=terrain, payload=payload)


def check_failure(loop: LayeredLoop, spec: GaitSpec, stance: np.ndarray) -> str:
    """The first failure criterion that the current state violates, or ''."""
    f = spec.failure
    x = loop.x
    # the sum is NaN or inf if an entry is (or on overflow, which is a divergence too)
    if not math.isfinite(float(loop.data.qpos.sum())):
        return "simulation diverged (state not finite)"
    tilt = max(abs(x[6]), abs(x[7]))
    if tilt > f.max_tilt_rad:
        return tilt_reason(tilt, f.max_tilt_rad)
    if not f.com_height_min_m <= x[2] <= f.com_height_max_m:
        return f"COM height {x[2]:.3f} m outside the band"
    for leg in np.flatnonzero(stance).tolist():
        reach = loop.meas.leg_reach_of(loop.data, leg)
        if reach > f.max_leg_reach_m:
            return f"foot {LEGS[leg]} {reach:.2f} m from its hip (reach)"
    return ""

def run_a1_trial(
    spec: GaitSpec,
    scenario: Scenario,
    law: RobustLaw,
    *,
    video: Path | None = None,
    video_size: tuple[int, int] | None = None,
    viewer: bool = False,
    progress: Callable[[float], None] | None = None,
    config: LayeredConfig | None = None,
    duration_s: float | None = None,
    model_path: str | Path | None = None,
) -> TrialLog:
    """One closed-loop run of the layered controller on the A1 with ``law`` (K = 0: normal).

    Parameters
    ----------
    spec : GaitSpec
        Gait, MPC (eq. 5), WBC (eq. 33) and validation settings.
    scenario : Scenario
        Disturbance, payload and terrain (``spec.scenario(name)``).
    law : RobustLaw
        The robust term of eq. (22), phase-locked to the gait clock.
    video : Path, optional
        Write an mp4 (offscreen EGL rendering, 30 fps) of the run here.
    video_size : (int, int), optional
        Its frames' (width, height) in pixels (default 320 x 240).
    viewer : bool
        Show the run in MuJoCo's passive viewer, paced to real time (needs a display; a
        one-line :class:`~robustgait.sim.video.ViewerError` otherwise).
    progress : callable, optional
        Called with the completed fraction (0 to 1) every 0.5 s of simulated time.
    config : LayeredConfig, optional
        Design choices of the layered loop (defaults documented there).
    duration_s : float, optional
        Simulate this long instead of ``scenario.duration_s`` (tests, benchmarks).
    model_path : str or Path, optional
        Another A1 description (MJCF with the names of :mod:`robustgait.model.a1_names`).

    Returns
    -------
    TrialLog
        ``data``, one row per MPC sample (160 Hz; 1 ms quantities are means over the
        sample's 6 or 7 WBC steps): ``t`` (s); ``base_pos``, ``base_quat`` (trunk free
        joint), ``base_vel`` (world), ``base_omega`` (body); ``com``; ``q_joint`` (12);
        ``x_srb`` (the MPC state x~), ``z`` (x~ and the stance footholds, relative to the
        reference), ``ref_xy``; ``v`` (robust term), ``f_des`` (4, 3), ``f_real`` (4, 3,
        MuJoCo contact forces on the feet), ``f_wbc`` (4, 3, the WBC QP's forces), ``tau``
        (12), ``w`` (3); ``contact`` (scheduled) and ``contact_measured`` (4,);
        ``mpc_margin``, ``mpc_constraint_active``, ``wbc_delta_norm``, ``y_error``;
        ``transmission_probe`` (n_probe, 6). ``attrs``: the outcome (``survived``,
        ``failure_time_s``, ``failure_reason``), ``mean_forward_speed_mps``, ``max_abs_y_m``,
        timing (``mpc_time_*_ms`` (the MPC QP), ``wbc_time_*_ms``, ``tick_time_*_ms``:
        median, p99, max; ``deadline_misses_1ms``; ``real_time_factor``; ``time_us_per_ms_*``
        per component, :mod:`robustgait.sim.timing`), ``wbc_fallbacks``,
        ``force_transmission*`` (slopes, trap 20), ``f_des_gap_rms_N`` and more.
    """
    T = scenario.duration_s if duration_s is None else duration_s
    if not (math.isfinite(T) and T > 0):
        raise A1TrialError(f"duration_s must be > 0 s (got {T})")
    recorder_video = None
    if video is not None:
        from robustgait.sim.video import VideoRecorder, check_video_writer

        check_video_writer(Path(video))
    view = None
    if viewer:
        from robustgait.sim.video import open_viewer

        open_viewer_fn = open_viewer
    source = robot_source(spec, None if model_path is None else str(model_path))
    model = build_scene(scenario, source)
    if config is None:
        config = layered_config(spec)
    force = disturbance(scenario, config.law_start_s + config.law_ramp_s)
    loop = layered_loop(spec, law, model, force, config)
    if video is not None:
        recorder_video = VideoRecorder(model, Path(video), *(video_size or ()))
    if viewer:
        view = open_viewer_fn(model, loop.data)
    order = [model.jnt_dofadr[model.joint(n).id] - 6 for n in JOINT_NAMES]
    rec = Recorder(int(math.ceil(T / loop.dt)) + 2, order)  # samples k dt <= T, and one spare
    n_steps = int(round(T / loop.h))
    outcome = Outcome(True)
    next_progress = PROGRESS_EVERY_S
    stumble_steps = 0
    bad_qacc = int(mujoco.mjtWarning.mjWARN_BADQACC)
    warnings = loop.data.warning.number  # a view of MuJoCo's warning counters
    wall0 = time.perf_counter()
    timer, clock = loop.stats.timer, time.perf_counter
    extras = recorder_video is not None or view is not None or progress is not None
    try:
        for _ in range(n_steps):
            try:
                loop.tick_begin()
            except MPCError as exc:
                outcome = Outcome(False, loop.t_s, f"MPC QP failed: {exc}")
                break
            if loop.mpc_ran:
                c = clock()
                rec.sample(loop, loop.t_s)
                c = timer.add(LoopTimer.LOGGING, c)
                reason = check_failure(loop, spec, loop.contact)
                timer.add(LoopTimer.CHECKS, c)
                if reason:
                    outcome = Outcome(False, loop.t_s, reason)
                    break
            loop.tick_end()
            c = clock()
            rec.accumulate(loop)
            c = timer.add(LoopTimer.LOGGING, c)
            g_robot, g_world, n_stumble = loop.touch  # scanned with the contact forces
            stumble_steps += n_stumble > 0
            if g_robot >= 0:
                outcome = Outcome(
                    False,
                    loop.t_s,
                    f"{_geom_name(model, g_robot)} touched the {_geom_name(model, g_world)}",
                )
                break
            if warnings[bad_qacc] > 0:
                outcome = Outcome(False, loop.t_s, "simulation diverged (bad acceleration)")
                break
            timer.add(LoopTimer.CHECKS, c)
            if not extras:
                continue
            if recorder_video is not None:
                recorder_video.maybe_frame(loop.data, loop.meas.trunk)
            if view is not None:
                if not view.is_running():
                    break
                view.pace(loop.data)
            if progress is not None and loop.t_s >= next_progress:
                progress(min(1.0, loop.t_s / T))
                next_progress += PROGRESS_EVERY_S
    finally:
        wall = time.perf_counter() - wall0
        if recorder_video is not None:
            recorder_video.close()
        if view is not None:
            view.close()
    if progress is not None:
        progress(1.0)
    log = assemble_log(loop, spec, scenario, law, rec.arrays(), outcome, wall)
    log.attrs["calf_block_contact_steps"] = stumble_steps
    return log


def _geom_name(model: mujoco.MjModel, g: int) -> str:
    """The geom's name, else its body's (``FR_calf link``): a failure names the link, never a
    bare geom number."""
    name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g)
    if not name:
        body = int(model.geom_bodyid[g])
        link = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, body) or f"body {body}"
        name = "ground" if body == 0 else f"{link} link"
    return "ground" if name == "floor" else name


def measured_orbit(
    spec: GaitSpec, normal: RobustLaw, periods: int = 8, model_path: str | None = None
) -> np.ndarray:
    """The A1's own limit cycle under the normal MPC, as x*_k for eq. (22) on the A1.

    The full-order robot does not settle on the template orbit (it sits a few cm and about a
    degree away), so a template x*_k would make the robust term act on a permanent offset.
    This runs the normal MPC on flat ground for ``spec.a1.orbit_settle_s`` and averages the
    measured augmented state z over the last ``periods`` gait periods, phase by phase.
    Returns (M+1, n) with row M equal to row 0.
    """
    flat = Scenario(kind="none", duration_s=spec.a1.orbit_settle_s)
    log = run_a1_trial(spec, flat, normal, model_path=model_path)
    if not log.survived:
        raise A1TrialError(
            f"the normal MPC fell while measuring the A1 limit cycle ({log.attrs['failure_reason']}"
            "); set a1.orbit = 'template'"
        )
    M = normal.M
    z, t = log.data["z"], log.data["t"]
    k = np.rint(t / spec.gait.dt_s).astype(int)
    last = k.max()
    Z = np.zeros((M + 1, z.shape[1]))
    for phase in range(M):
        rows = (k % M == phase) & (k > last - periods * M)
        if not rows.any():
            raise A1TrialError("a1.orbit_settle_s is too short to measure the limit cycle")
        Z[phase] = z[rows].mean(axis=0)
    Z[M] = Z[0]
    return Z
