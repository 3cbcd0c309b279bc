"""One compiled pass over MuJoCo's contacts after ``mj_step2``.

At every 1 ms step the validation needs two things from the contact list: the ground-reaction
forces on the four feet (the realized forces of the log, ``docs/design.md``, Trap 14: read
after ``mj_step2``) and the fall criterion's non-foot touches (``docs/design.md``, Trap 28). In
Python the two were separate loops over the contacts, each with a ``mj_contactForce`` call and
a small matrix product per contact (≈ 45 µs per step together, about 3 bare ``mj_step``); here
they are one numba loop over arrays MuJoCo already holds.

With elliptic friction cones (the project's model, facts §7) ``mj_contactForce`` is a copy of
the contact's ``efc_force`` rows (normal, then tangents, in the contact frame); this kernel
reads them the same way. A model with pyramidal cones (``--model``) takes the Python path of
:meth:`robustgait.sim.measure.SRBMeasure.foot_forces`, which calls ``mj_contactForce``.

Geom classes (one int per geom, :func:`geom_classes`): 0..3 the foot of leg ``LEGS[k]``;
``WORLD`` a world geom; ``BLOCK`` a terrain block (a world geom); ``CALF`` a calf capsule;
``ROBOT`` any other robot geom.
"""

from __future__ import annotations

import numpy as np

from robustgait.jit import kernel

__all__ = ["BLOCK", "CALF", "ROBOT", "WORLD", "geom_classes", "scan_contacts"]

WORLD, BLOCK, CALF, ROBOT = -1, -2, -3, -4


def geom_classes(
    foot_of_geom: np.ndarray, robot: np.ndarray, calf: np.ndarray, block: np.ndarray
) -> np.ndarray:
    """The class code (ngeom,) of every geom from the per-geom masks (module text)."""
    out = np.where(robot, ROBOT, WORLD)
    out[robot & calf] = CALF
    out[~robot & block] = BLOCK
    feet = foot_of_geom >= 0
    out[feet] = foot_of_geom[feet]
    return out.astype(np.int64)


# Explicit array types of "any" layout: MuJoCo's contact fields are strided views of its
# contact structs, and one compiled version then serves every call (compiled at import, or
# loaded from numba's cache).
_SIGNATURE = (
    "void(int32[:, :], int32[:], int32[:], float64[:, :], float64[:], float64[:, :], "
    "float64[:], float64[:, :], int64[:], int64[:], float64[:], float64[:, :], int64[:])"
)


@kernel(_SIGNATURE)
def scan_contacts(
    geom, efc_address, dim, frame, dist, pos, efc_force, site_xpos, classes, foot_sites,
    limits, f_out, touch,
):  # fmt: skip
    """Foot forces (world axes, on the robot) and the first failing touch, in one pass.

    ``limits`` = (penetration tolerance, squared foot-zone radius, blocks fail (0/1)).
    ``f_out`` (4, 3) gets the sum over each foot's contacts with the world of
    ``frameᵀ f_contact`` (the force acts on geom2 as MuJoCo gives it, on geom1 with the
    opposite sign); a foot's contacts are those of its foot geom and those of any other robot
    geom whose contact point lies inside the foot zone (the nearest foot's). ``touch`` (3,)
    gets (robot geom, world geom, stumbles): the first contact, in MuJoCo's order, of a
    non-foot robot geom with the world, outside every foot zone, that counts as a failure
    (-1, -1 if none) and the number of calf-on-block contacts before it (the rules of
    :meth:`robustgait.sim.measure.SRBMeasure.ground_touches`).
    """
    for k in range(4):
        for j in range(3):
            f_out[k, j] = 0.0
    touch[0] = -1
    touch[1] = -1
    touch[2] = 0
    tol, zone2, blocks_fail = limits[0], limits[1], limits[2] != 0.0
    failed = False
    for i in range(geom.shape[0]):
        g1, g2 = geom[i, 0], geom[i, 1]
        c1, c2 = classes[g1], classes[g2]
        robot1, robot2 = c1 >= 0 or c1 <= CALF, c2 >= 0 or c2 <= CALF
        if robot1 == robot2:
            continue
        # Foot forces: a foot against the world, or any robot geom touching it inside a foot's
        # zone (a lower-calf capsule that carries the load next to the foot sphere).
        foot = c2 if c2 >= 0 else c1
        if foot < 0:
            best = zone2
            for k in range(4):
                s = 0.0
                for j in range(3):
                    d = site_xpos[foot_sites[k], j] - pos[i, j]
                    s += d * d
                if s <= zone2 and (foot < 0 or s < best):
                    foot, best = k, s
        if foot >= 0:
            adr = efc_address[i]
            if adr >= 0:
                n = min(dim[i], 3)
                sign = 1.0 if robot2 else -1.0
                for j in range(3):
                    s = 0.0
                    for r in range(n):
                        s += frame[i, 3 * r + j] * efc_force[adr + r]
                    f_out[foot, j] += sign * s
            continue
        if failed:
            continue
        # Fall criterion: a non-foot robot geom that really touches the world, away from feet.
        if dist[i] >= -tol:
            continue
        g_robot, g_world = (g1, g2) if robot1 else (g2, g1)
        if classes[g_robot] == CALF and classes[g_world] == BLOCK and not blocks_fail:
            touch[2] += 1
            continue
        touch[0] = g_robot
        touch[1] = g_world
        failed = True
