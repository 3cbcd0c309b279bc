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

from robustgait.control.mpc import MPCError
from robustgait.control.robust_law import RobustLaw
from robustgait.errors import UserError
from robustgait.sim.a1 import LEGS, Payload, load_scene
from robustgait.sim.disturbances import make_disturbance
from robustgait.sim.layered import (
    CONTACT_FORCE_MIN_N,
    TICK_RECORD,
    TICK_RECORD_SIZE,
    LayeredConfig,
    LayeredLoop,
    deadline_misses,
    layered_config_from_spec,
)
from robustgait.sim.terrain import BlockTerrain
from robustgait.sim.timing import LoopTimer, timing_attrs
from robustgait.spec import GaitSpec, Scenario
from robustgait.validation.metrics import force_transmission, recovery_time_s
from robustgait.validation.trial import Outcome, TrialLog

__all__ = ["A1TrialError", "build_scene", "force_transmission", "run_a1_trial"]

PROGRESS_EVERY_S = 0.5  # progress callback period in simulated time


class A1TrialError(UserError, ValueError):
    """A trial request that cannot run (the message names the argument and the fix)."""


def build_scene(scenario: Scenario, model_path: str | Path | None = None) -> mujoco.MjModel:
    """The MuJoCo scene of a scenario (flat or seeded blocks, optional payload) on our A1 or
    on the MJCF at ``model_path`` (:func:`robustgait.sim.a1.load_scene`)."""
    sc = scenario
    terrain = (
        BlockTerrain(sc.terrain_length_m, block_height_m=sc.terrain_block_height_m, seed=sc.seed)
        if sc.terrain
        else None
    )
    payload = Payload(mass_kg=sc.payload_kg) if sc.payload_kg > 0 else None
    return load_scene(model_path, terrain=terrain, payload=payload)


class _Recorder:
    """Rows at every MPC sample and interval means of the 1 ms quantities, preallocated.

    Every sample writes one row of a float matrix in place (its columns are the fields of
    :attr:`SAMPLES`, in order); the 1 ms quantities are the loop's ``tick_record``
    (:data:`~robustgait.sim.layered.TICK_RECORD`), summed each step and averaged per interval.
    """

    #: instantaneous values at each MPC sample: name, shape (columns of one row, in order)
    SAMPLES: tuple[tuple[str, tuple[int, ...]], ...] = (
        ("t", ()),
        ("base_pos", (3,)),  # base_pos, base_quat, q_joint: qpos[0:19]
        ("base_quat", (4,)),
        ("q_joint", (12,)),
        ("base_vel", (3,)),  # base_vel, base_omega: qvel[0:6]
        ("base_omega", (3,)),
        ("com", (3,)),
        ("x_srb", (12,)),
        ("z", (16,)),
        ("ref_xy", (2,)),
        ("v", (12,)),
        ("f_des", (4, 3)),
        ("contact", (4,)),
        ("mpc_margin", ()),
        ("mpc_constraint_active", ()),
    )
    BOOLEAN = frozenset({"contact", "mpc_constraint_active"})

    def __init__(self, n_samples: int) -> None:
        self._rows = np.zeros((n_samples, _width(self.SAMPLES)))
        self._means = np.zeros((n_samples, TICK_RECORD_SIZE))
        self._acc = np.zeros(TICK_RECORD_SIZE)
        self._i = 0  # rows written
        self._j = 0  # intervals closed
        self._n = 0  # steps summed in the open interval

    def close_interval(self) -> None:
        if self._n == 0:
            return
        np.divide(self._acc, self._n, out=self._means[self._j])
        self._j += 1
        self._acc[:] = 0.0
        self._n = 0

    def sample(self, loop: LayeredLoop, t_s: float) -> None:
        """Instantaneous values at the MPC sample (kinematics current: after mj_step1)."""
        self.close_interval()
        d = loop.data
        r = self._rows[self._i]
        r[0] = t_s
        r[1:20] = d.qpos[0:19]
        r[20:26] = d.qvel[0:6]
        r[26:29] = d.subtree_com[loop.meas.trunk]
        r[29:41] = loop.x
        r[41:57] = loop.z
        r[57:59] = loop.reference_xy(t_s)
        r[59:71] = loop.v
        r[71:83] = loop.f_des.reshape(12)
        r[83:87] = loop.contact
        r[87] = loop.mpc_margin_N
        r[88] = loop.mpc_active
        self._i += 1

    def accumulate(self, loop: LayeredLoop) -> None:
        """1 ms quantities after mj_step2: realized and WBC forces, torques, disturbance."""
        np.add(self._acc, loop.tick_record, out=self._acc)
        self._n += 1

    def arrays(self) -> dict[str, np.ndarray]:
        self.close_interval()
        n = min(self._i, self._j)
        out = _columns(self._rows[:n], self.SAMPLES)
        out.update(_columns(self._means[:n], TICK_RECORD))
        for key in self.BOOLEAN:
            out[key] = out[key].astype(bool)
        return out


def _width(fields: tuple[tuple[str, tuple[int, ...]], ...]) -> int:
    return sum(math.prod(shape) for _, shape in fields)


def _columns(
    rows: np.ndarray, fields: tuple[tuple[str, tuple[int, ...]], ...]
) -> dict[str, np.ndarray]:
    """The fields of a row matrix as arrays (n, *shape), copies."""
    out, i = {}, 0
    for key, shape in fields:
        size = math.prod(shape)
        out[key] = rows[:, i : i + size].reshape((rows.shape[0], *shape)).copy()
        i += size
    return out


def _check_failure(loop: LayeredLoop, spec: GaitSpec, stance: np.ndarray) -> str:
    """The first failure criterion that the current state violates, or ''."""
    f = spec.failure
    x = loop.x
    # the sum is NaN or inf if an entry is (or on overflow, which is a divergence too)
    if not math.isfinite(float(loop.data.qpos.sum())):
        return "simulation diverged (state not finite)"
    tilt = max(abs(x[6]), abs(x[7]))
    if tilt > f.max_tilt_rad:
        return f"tilt {math.degrees(tilt):.0f} deg beyond the limit"
    if not f.com_height_min_m <= x[2] <= f.com_height_max_m:
        return f"COM height {x[2]:.3f} m outside the band"
    for leg in np.flatnonzero(stance).tolist():
        reach = loop.meas.leg_reach_of(loop.data, leg)
        if reach > f.max_leg_reach_m:
            return f"foot {LEGS[leg]} {reach:.2f} m from its hip (reach)"
    return ""


def _nanmedian(a: np.ndarray) -> np.ndarray:
    """Column medians ignoring NaN (failed probe solves); NaN for an all-NaN column."""
    out = np.full(a.shape[1], np.nan)
    for j in range(a.shape[1]):
        col = a[:, j][np.isfinite(a[:, j])]
        if col.size:
            out[j] = float(np.median(col))
    return out


def _stats_ms(times_s: list[float]) -> dict[str, float]:
    a = np.asarray(times_s) * 1e3
    if a.size == 0:
        return {"median": float("nan"), "p99": float("nan"), "max": float("nan")}
    return {
        "median": float(np.median(a)),
        "p99": float(np.percentile(a, 99)),
        "max": float(a.max()),
    }


def run_a1_trial(
    spec: GaitSpec,
    scenario: Scenario,
    law: RobustLaw,
    *,
    peak_N: float | None = None,
    video: Path | None = None,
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
    peak_N : float, optional
        Overrides the push peak or the random-force magnitude.
    video : Path, optional
        Write an mp4 (offscreen EGL rendering, 30 fps) of the run here.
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
    if peak_N is not None and not (math.isfinite(peak_N) and peak_N >= 0):
        raise A1TrialError(f"peak_N must be a finite force >= 0 N (got {peak_N})")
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
    model = build_scene(scenario, model_path)
    if config is None:
        config = layered_config_from_spec(spec)
    force = make_disturbance(scenario, peak_N, config.law_start_s + config.law_ramp_s)
    loop = LayeredLoop(spec, law, model, force, config)
    if video is not None:
        recorder_video = VideoRecorder(model, Path(video))
    if viewer:
        view = open_viewer_fn(model, loop.data)
    rec = _Recorder(int(math.ceil(T / loop.dt)) + 2)  # samples k dt <= T, and one spare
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
                reason = _check_failure(loop, spec, loop.contact)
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
    log = _log(loop, spec, scenario, law, rec.arrays(), outcome, wall)
    log.attrs["calf_block_contact_steps"] = stumble_steps
    return log


def _geom_name(model: mujoco.MjModel, g: int) -> str:
    name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or f"geom {g}"
    return "ground" if name == "floor" else name


def _log(
    loop: LayeredLoop,
    spec: GaitSpec,
    scenario: Scenario,
    law: RobustLaw,
    data: dict[str, np.ndarray],
    outcome: Outcome,
    wall_s: float,
) -> TrialLog:
    t = data["t"]
    n = t.size
    M = loop.sched.M
    ks = np.arange(n) % M
    com = data["com"]
    # Lateral error against the straight line of the start (+ the orbit's own y offset).
    y_line = loop.ref0_xy[1] + law.Z_star[ks, 1]
    y_err = com[:, 1] - y_line
    sim_s = loop.t_s
    f_des, f_real, f_wbc = data["f_des"], data["f_real"], data["f_wbc"]
    stance = data["contact"].astype(bool)
    contact_measured = f_real[:, :, 2] > CONTACT_FORCE_MIN_N
    gap = (f_wbc - f_des)[stance]
    trans = force_transmission(f_des, f_real, stance, M)
    probes = np.asarray(loop.stats.probe_slopes).reshape(-1, 6)
    probe = _nanmedian(probes)
    mpc_ms, wbc_ms = _stats_ms(loop.stats.mpc_times_s), _stats_ms(loop.stats.wbc_times_s)
    tick_ms = _stats_ms(loop.stats.tick_times_s)
    end_push = scenario.end_s if scenario.kind == "push" else 0.0
    log = TrialLog(controller=law.name)
    log.data = {
        **data,
        "contact": stance,
        "contact_measured": contact_measured,
        "y_error": y_err,
        "transmission_probe": probes,
    }
    log.units = {
        "t": "s",
        "base_pos": "m",
        "base_vel": "m/s (world)",
        "base_omega": "rad/s (body)",
        "q_joint": "rad",
        "com": "m",
        "ref_xy": "m",
        "v": "N",
        "f_des": "N",
        "f_real": "N",
        "f_wbc": "N",
        "tau": "N m",
        "w": "N",
        "y_error": "m",
        "wbc_delta_norm": "m/s^2",
        "mpc_margin": "N",
    }
    duration = float(t[-1] - t[0]) if n > 1 else 0.0
    attrs: dict[str, object] = {
        **outcome.attrs(),
        "plant": "a1",
        "scenario_kind": scenario.kind,
        "push_start_s": scenario.start_s if scenario.kind == "push" else float("nan"),
        "push_end_s": scenario.end_s if scenario.kind == "push" else float("nan"),
        "payload_kg": scenario.payload_kg,
        "terrain": scenario.terrain,
        "simulated_s": sim_s,
        "mean_forward_speed_mps": float((com[-1, 0] - com[0, 0]) / duration)
        if duration > 0
        else float("nan"),
        "max_abs_y_m": float(np.max(np.abs(y_err))) if n else float("nan"),
        "recovery_time_s": recovery_time_s(t, y_err, end_push, spec.validation.recovery_band_m)
        if outcome.survived and n
        else float("nan"),
        "real_time_factor": sim_s / wall_s if wall_s > 0 else float("nan"),
        **timing_attrs(loop.stats.timer, sim_s),
        "wall_time_s": wall_s,
        "mpc_time_median_ms": mpc_ms["median"],
        "mpc_time_p99_ms": mpc_ms["p99"],
        "mpc_time_max_ms": mpc_ms["max"],
        "mpc_calls": len(loop.stats.mpc_times_s),
        "wbc_time_median_ms": wbc_ms["median"],
        "wbc_time_p99_ms": wbc_ms["p99"],
        "wbc_time_max_ms": wbc_ms["max"],
        "tick_time_median_ms": tick_ms["median"],
        "tick_time_p99_ms": tick_ms["p99"],
        "tick_time_max_ms": tick_ms["max"],
        "deadline_misses_1ms": deadline_misses(loop.stats.tick_times_s),
        "wbc_steps": loop.wbc.n_steps,
        "wbc_fallbacks": loop.wbc.n_failures,
        "projections": loop.stats.projections,
        "f_des_gap_rms_N": float(np.sqrt(np.mean(gap**2))) if gap.size else float("nan"),
        "f_des_gap_rms_xyz_N": np.sqrt(np.mean(gap**2, axis=0)) if gap.size else np.full(3, np.nan),
        "f_real_gap_rms_xyz_N": np.sqrt(np.mean((f_real - f_des)[stance] ** 2, axis=0))
        if gap.size
        else np.full(3, np.nan),
        "force_transmission": np.array([trans["raw_x"], trans["raw_y"], trans["raw_z"]]),
        "force_transmission_detrended": np.array(
            [trans["detrended_x"], trans["detrended_y"], trans["detrended_z"]]
        ),
        "force_transmission_probe_fdes": probe[0:3],
        "force_transmission_probe_plan": probe[3:6],
        "force_transmission_definition": "raw: slope of realized on desired stance forces "
        "(x, y, z) over the run; detrended: the same after removing each gait phase's mean; "
        "probe_fdes: median change of the WBC's forces per N of f_des change with the other "
        "targets fixed (re-solved QP, trap 20); probe_plan: the same with the base target "
        "re-planned from the changed f_des",
        "contact_mismatch_fraction": float(np.mean(contact_measured != stance)) if n else 0.0,
        "feedback": spec.validation.feedback,
        "position_feedback": law.position_feedback,
        "reanchor_xy": spec.validation.reanchor_xy,
        "base_target": loop.config.base_target,
        "max_abs_v_N": float(np.abs(data["v"]).max()) if n else 0.0,
        "mpc_constraint_active_fraction": float(np.mean(data["mpc_constraint_active"]))
        if n
        else 0.0,
    }
    log.attrs = attrs
    return log


def measured_orbit(spec: GaitSpec, normal: RobustLaw, periods: int = 8) -> np.ndarray:
    """The A1's own limit cycle under the normal MPC, as x*_k for eq. (22) on the A1.

    The full-order robot does not settle on the template orbit (it sits a few cm and about a
    degree away), so a template x*_k would make the robust term act on a permanent offset.
    This runs the normal MPC on flat ground for ``spec.a1.orbit_settle_s`` and averages the
    measured augmented state z over the last ``periods`` gait periods, phase by phase.
    Returns (M+1, n) with row M equal to row 0.
    """
    flat = Scenario(kind="none", duration_s=spec.a1.orbit_settle_s)
    log = run_a1_trial(spec, flat, normal)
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
