"""The controllers of a validation: the normal MPC, the two synthesized robust laws (eq. 22)
from the artifacts, the correction of least periodic H2 norm to the survival output, and a
hand-made baseline.

``h2_foothold`` adds the foothold as a second input (``synth.h5/periodic_foothold``,
``analysis/foothold_channel.py``): a touchdown offset on Raibert's footholds beside the force
term, both of least periodic H2 norm to the same output.

``h2_velocity`` is the same design through another channel: a change of the horizontal
velocity the MPC tracks over its horizon (``synth.h5/periodic_velocity``,
``analysis/velocity_channel.py``), so the MPC plans the forces for it.

``h2_periodic`` is the gain ``synth.h5/periodic_bound`` (``analysis/periodic_gain.py``): the
constant K of v = K Lambda_inv_k dz that minimizes the tune stage's certified periodic H2 norm
(w -> survival output) of the closed loop, the correction redesigned on the tuned MPC. It is
applied exactly as the LMI gains are.

``h2_observer`` is the observer's loop with a force term designed on it: the normal MPC
predicting with the disturbance observer's estimate (at the L and c of ``synth.observer_*``,
stored with the gain) plus v = K Lambda_inv_k dz of least periodic H2 norm on that loop
(``synth.h5/periodic_observer_bound``, ``analysis/observer_channel.py``).

``lean`` is the normal MPC whose landing feet lean against a sustained force: a disturbance
observer (filtered over one stance by default, ``validate.lean_filter_s``) estimates the
horizontal force, and both landing feet move downwind by ``validate.lean_share`` h / (m g) per
newton of it (the static balance, ``RobustLaw.lean_offset``), each component clipped to
``validate.lean_max_m``; the MPC's prediction is the normal one. ``h2_observer_lean`` is
``h2_observer`` with the same lean on its own observer's estimate.

``damper`` is the obvious alternative a synthesis must beat: a horizontal force
``-d (rdot - rdot*_k)`` on the COM (``validate.damper_Ns_per_m``), split equally over the
stance legs and limited in size like the robust terms (``validate.v_max_N``). It is written
as a RobustLaw with ``Lambda_inv = I``, so every plant applies it exactly like the others.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

import numpy as np

from robustgait.artifacts import Artifact, Group
from robustgait.control.robust_law import RobustLaw
from robustgait.control.vertex_policy import VertexNetwork
from robustgait.spec import GaitSpec

RMPC_CONTROLLERS = {"rmpc2": 2, "rmpc3": 3}
"""The RL-based robust MPC with 2 and 3 learned vertices: controller name -> p."""
PERIODIC = "h2_periodic"
#: The force term and a touchdown offset of least periodic H2 norm (``synth.h5/periodic_foothold``).
FOOTHOLD = "h2_foothold"
#: The change of the MPC's tracked velocity of least periodic H2 norm (``periodic_velocity``).
VELOCITY = "h2_velocity"
#: The normal MPC predicting with a disturbance observer's estimate (``validate.observer_*``).
OBSERVER = "observer"
#: A force term of least periodic H2 norm on the observer's loop (``periodic_observer_bound``).
OBSERVER_FORCE = "h2_observer"
#: The normal MPC whose landing feet lean against an observer's estimated force
#: (``validate.lean_*``).
LEAN = "lean"
#: ``h2_observer`` whose landing feet also lean against its observer's estimate.
OBSERVER_LEAN = "h2_observer_lean"
CONTROLLERS = (
    "normal", "h2", "hinf", "damper", PERIODIC, FOOTHOLD, VELOCITY, OBSERVER, OBSERVER_FORCE,
    LEAN, OBSERVER_LEAN, *RMPC_CONTROLLERS,
)  # fmt: skip
#: ``--controller all``: the controllers built by the synthesis pipeline (the RL-based ones
#: need ``robustgait train-rmpc`` first and are named explicitly).
ALL = ("normal", "h2", "hinf", "damper")
SYNTHESIZED = ("h2", "hinf")
#: Controller -> the synth.h5 group holding its gain K.
SYNTH_GAINS = {
    "h2": "h2",
    "hinf": "hinf",
    PERIODIC: "periodic_bound",
    FOOTHOLD: "periodic_foothold",
    VELOCITY: "periodic_velocity",
    OBSERVER_FORCE: "periodic_observer_bound",
    OBSERVER_LEAN: "periodic_observer_bound",
}
#: Stance legs that share the damper's force (a trot has two on the ground at every sample).
STANCE_LEGS = 2


def damper_gain(n: int, d_Ns_per_m: float) -> np.ndarray:
    """G (12, n): each leg's horizontal force -d/2 times the COM's horizontal velocity error."""
    G = np.zeros((12, n))
    for leg in range(4):
        G[3 * leg, 3] = G[3 * leg + 1, 4] = -d_Ns_per_m / STANCE_LEGS
    return G


def upstream_stages(controllers: tuple[str, ...]) -> tuple[str, ...]:
    """The artifacts the laws of ``controllers`` are built from (``rmpc2``, ``rmpc3``: their
    weights artifacts, :func:`robustgait.pipeline.read_upstream` finds them)."""
    synthesized = any(c in SYNTH_GAINS for c in controllers)
    base = ("gait", "floquet", "synth") if synthesized else ("gait",)
    return base + tuple(c for c in RMPC_CONTROLLERS if c in controllers)


def laws_from_artifacts(
    spec: GaitSpec, arts: Mapping[str, Artifact], controllers: tuple[str, ...]
) -> dict[str, RobustLaw]:
    """RobustLaw per controller (K = 0 for 'normal') from the upstream artifacts
    (:func:`upstream_stages`; the pipeline reads them)."""
    gait = arts["gait"]
    Z, contact = gait["z_aug"], gait["contact"]
    laws: dict[str, RobustLaw] = {}
    for c in controllers:
        if c == "normal":
            laws[c] = RobustLaw.zero(Z, contact)
            continue
        if c == OBSERVER:
            va = spec.validation
            fields = observer_fields(va.observer_gain, va.observer_feedforward, spec)
            laws[c] = dataclasses.replace(RobustLaw.zero(Z, contact), name=c, **fields)
            continue
        if c == LEAN:
            fields = lean_controller_fields(spec)
            laws[c] = dataclasses.replace(RobustLaw.zero(Z, contact), name=c, **fields)
            continue
        if c in RMPC_CONTROLLERS:
            net = network_of_artifact(arts[c])
            if spec.validation.rmpc_vertices == "orbit_mean":
                net = net.orbit_mean(spec.gait.speed_mps)
            laws[c] = dataclasses.replace(RobustLaw.zero(Z, contact), name=c, rmpc=net)
            continue
        if c == "damper":
            n = Z.shape[1]
            laws[c] = RobustLaw(
                K=damper_gain(n, spec.validation.damper_Ns_per_m),
                Lambda_inv=np.stack([np.eye(n)] * 2),
                Z_star=Z,
                contact=contact,
                name=c,
                v_max_N=spec.validation.v_max_N,
            )
            continue
        fl, syn = arts["floquet"], arts["synth"]
        S = fl["S"]
        n = S.shape[1]
        gains = syn.group(SYNTH_GAINS[c]).data
        fields = {
            "K": gains["K"],
            "Lambda_inv": fl["Lambda_inv"],
            "S": None if S.shape[0] == n and np.allclose(S, np.eye(n)) else S,
            "Z_star": Z[:, :n],
            "contact": contact,
            "position_feedback": spec.validation.position_feedback,
            "name": c,
            "v_max_N": spec.validation.v_max_N,
        }
        laws[c] = RobustLaw(**(fields | channel_fields(c, gains, spec)))
    return laws


def observer_fields(gain, feedforward, spec: GaitSpec) -> dict:
    """The RobustLaw fields of a disturbance observer of filter gain L and feedforward share c,
    clipped at ``validate.observer_max_N``, its innovation at ``validate.observer_innovation_N``
    (both controllers: the limits are not part of the linear design)."""
    return {"observer_gain": float(gain), "observer_feedforward": float(feedforward),
            "observer_max_N": spec.validation.observer_max_N,
            "observer_innovation_N": spec.validation.observer_innovation_N}  # fmt: skip


def lean_gain(spec: GaitSpec) -> float:
    """The lean's offset per newton (m/N): ``validate.lean_share`` times h / (m g), the static
    balance of a sustained horizontal force at the COM height (``RobustLaw.lean_offset``)."""
    r = spec.robot
    return spec.validation.lean_share * r.com_height_m / (r.mass_kg * r.gravity_mps2)


def lean_fields(spec: GaitSpec) -> dict:
    """The RobustLaw fields of the lean alone: its gain (:func:`lean_gain`) and its clip (x, y),
    ``validate.lean_max_m`` and laterally ``lean_max_y_m``."""
    va = spec.validation
    y_max = va.lean_max_m if va.lean_max_y_m is None else va.lean_max_y_m
    return {"lean_m_per_N": lean_gain(spec), "lean_max_m": (va.lean_max_m, y_max)}


def lean_controller_fields(spec: GaitSpec) -> dict:
    """The RobustLaw fields of ``lean``: the lean (:func:`lean_fields`) on an observer of time
    constant ``validate.lean_filter_s`` (default one stance) whose estimate, clipped where the
    offset is, moves only the landing feet (the MPC's prediction is the normal one)."""
    va, g = spec.validation, spec.gait
    filter_s = va.lean_filter_s or g.period_samples // 2 * g.dt_s
    return {"observer_gain": min(1.0, g.dt_s / filter_s),
            "observer_max_N": va.lean_max_m / lean_gain(spec), "observer_predicts": False,
            **lean_fields(spec)}  # fmt: skip


def channel_fields(c: str, gains: Mapping[str, np.ndarray], spec: GaitSpec) -> dict:
    """The RobustLaw fields of a controller's channel beyond the force term: the foothold's
    predictor (``h2_foothold``), the observer the gain was designed with (``h2_observer``),
    or the tracked velocity's gain in place of the force gain (``h2_velocity``); none for the
    others."""
    if c == FOOTHOLD:
        return {"foothold": gains["predictor"], "foothold_max_m": spec.validation.foothold_max_m}
    if c in (OBSERVER_FORCE, OBSERVER_LEAN):
        fields = observer_fields(gains["observer_gain"], gains["observer_feedforward"], spec)
        if c == OBSERVER_LEAN:
            fields |= lean_fields(spec)
        return fields
    if c == VELOCITY:
        K = gains["K"]
        return {"K": np.zeros((12, K.shape[1])), "K_ref": K,
                "ref_max_mps": spec.validation.velocity_max_mps}  # fmt: skip
    return {}




def weights_group(net: VertexNetwork, attrs: dict) -> Group:
    """The weights artifact's content: the layers, the bounds, the orbit, and ``attrs``
    (seed, training budget)."""
    data = {"d_max": net.d_max, "obs_scale": net.obs_scale, "x_star": net.x_star}
    for i, (W, b) in enumerate(zip(net.weights, net.biases, strict=True)):
        data[f"W{i}"], data[f"b{i}"] = W, b
    g = Group(data=data, attrs={"p": net.p, "layers": len(net.weights), **attrs})
    g.units.update({"d_max": "m/s^2 (0:3), rad/s^2 (3:6)"})
    return g


def network_of_artifact(art: Artifact) -> VertexNetwork:
    """The :class:`VertexNetwork` of a weights artifact (``rmpc<p>-seed<s>.h5``)."""
    n = int(art.attrs["layers"])
    return VertexNetwork(
        tuple(art[f"W{i}"] for i in range(n)),
        tuple(art[f"b{i}"] for i in range(n)),
        art["d_max"],
        art["obs_scale"],
        art["x_star"],
        int(art.attrs["p"]),
    )
