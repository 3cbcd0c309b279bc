"""Contact states for :func:`robustgait.sim.contacts.scan_contacts` and its Python form
(``SRBMeasure.foot_forces`` and ``SRBMeasure.ground_touches``), and plain per-contact oracles
of both (every contact through ``mj_contactForce``)."""

from __future__ import annotations

from collections.abc import Iterator

import mujoco
import numpy as np

from robustgait.model.a1_names import LEGS


def tumbling_states(
    model: mujoco.MjModel, seed: int, n_drops: int = 12, steps: int = 60, x_m=(-0.5, 1.5)
) -> Iterator[mujoco.MjData]:
    """Drops of the unactuated robot from random poses onto the scene: every kind of touch.

    Yields the same ``MjData`` after each ``mj_step`` (contacts and forces of that step)."""
    rng = np.random.default_rng(seed)
    data = mujoco.MjData(model)
    for _ in range(n_drops):
        mujoco.mj_resetDataKeyframe(model, data, 0)
        data.qpos[0] = rng.uniform(*x_m)
        data.qpos[1] = rng.uniform(-0.5, 0.5)
        data.qpos[2] = rng.uniform(0.05, 0.3)
        quat = rng.normal(size=4) * np.array([4.0, 1.0, 1.0, 1.0])  # mostly upright, some not
        data.qpos[3:7] = quat / np.linalg.norm(quat)
        data.qpos[7:] += rng.uniform(-0.6, 0.6, 12)
        data.qvel[:] = rng.normal(scale=0.5, size=model.nv)
        for _ in range(steps):
            mujoco.mj_step(model, data)
            yield data


def _robot_geom_mask(model: mujoco.MjModel) -> np.ndarray:
    """Boolean mask (ngeom,) of geoms on robot bodies (not on the world body)."""
    return model.geom_bodyid != 0


def ground_contacts(model: mujoco.MjModel, data: mujoco.MjData) -> list[str]:
    """Names of robot geoms other than the feet that touch the world (floor or blocks).

    The validation stage's failure test (the fall criterion of docs/design.md): the trunk or a
    knee-to-toe link touching the ground. Read after ``mj_step2`` (or ``mj_forward``) so the
    contacts are current.
    """
    robot = _robot_geom_mask(model)
    names: set[str] = set()
    for i in range(data.ncon):
        g1, g2 = int(data.contact.geom1[i]), int(data.contact.geom2[i])
        for g, other in ((g1, g2), (g2, g1)):
            if robot[g] and not robot[other]:
                name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or f"geom{g}"
                if not name.endswith("_foot"):
                    names.add(name)
    return sorted(names)


def foot_forces_world(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """Ground-reaction forces on the four feet, (4, 3) in world axes, legs in ``LEGS`` order.

    Sums every contact between a robot geom and a world geom that is a foot's: the foot geom's
    own, and any other robot geom's whose contact point lies within the foot radius plus
    ``FOOT_ZONE_M`` of a foot-site centre (the nearest one). Read after ``mj_step2`` (trap 14
    of docs/design.md), when ``efc_force`` belongs to the step just taken.
    """
    from robustgait.sim.measure import FOOT_ZONE_M

    foot_ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"{leg}_foot") for leg in LEGS]
    sites = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, f"{leg}_foot") for leg in LEGS]
    zone_m = float(model.geom_size[foot_ids[0], 0]) + FOOT_ZONE_M
    robot = _robot_geom_mask(model)
    out = np.zeros((4, 3))
    wrench = np.zeros(6)
    for i in range(data.ncon):
        g1, g2 = int(data.contact.geom1[i]), int(data.contact.geom2[i])
        if robot[g1] == robot[g2]:
            continue
        g_robot = g2 if robot[g2] else g1
        if g_robot in foot_ids:
            k = foot_ids.index(g_robot)
        else:
            dist = [float(np.linalg.norm(data.site_xpos[s] - data.contact.pos[i])) for s in sites]
            k = int(np.argmin(dist))
            if dist[k] > zone_m:
                continue
        mujoco.mj_contactForce(model, data, i, wrench)
        # Contact frame rows: normal (from geom1 to geom2), two tangents; the force acts on
        # geom2 with this sign and on geom1 with the opposite one.
        f_world = data.contact.frame[i].reshape(3, 3).T @ wrench[:3]
        out[k] += f_world if g_robot == g2 else -f_world
    return out
