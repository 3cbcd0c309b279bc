"""The polyhedral friction cone both control layers plan with (eq. 5's and eq. 33's cones).

The Coulomb cone ``||f_xy|| <= mu f_z`` is not a QP constraint; the paper replaces it by the
pyramid ``|f_x|, |f_y| <= (mu / sqrt 2) f_z``. That pyramid is the square *inscribed* in the
cone: it reaches the cone on the diagonals and keeps only cos(pi/4) = 70.7 % of it along each
axis, so with mu = 0.7 the total horizontal force a trot can push on one axis is 0.495 m g
(60.5 N for the A1), though the feet's own friction allows 0.8 m g (``docs/design.md``,
Trap 42).

:class:`FrictionCone` is the regular polygon of ``faces`` sides inscribed in the cone of the
planning ``mu`` (its vertices on the circle ``||f_xy|| = mu f_z``), with face normals in
opposite pairs at the angles ``2 pi i / faces``, i = 0 .. faces/2 - 1, so that ``faces`` a
multiple of 4 puts faces normal to the x and y axes. Each face is the row

.. math:: \\cos\\theta_i f_x + \\sin\\theta_i f_y - \\mu\\cos(\\pi/n) f_z \\le 0,

so it keeps ``cos(pi/n)`` of the cone in every direction (92.4 % for 8, 98.3 % for 16) and
exactly that on each axis. ``faces = 4`` is the paper's pyramid, row for row and bit for bit
(the rows +x, -x, +y, -y with the coefficient ``mu / sqrt 2``), so the paper's specs keep their
QP. The safety margin is the one stated rule of the tune stage: the polygon is inscribed in
the cone of ``plant mu - friction_margin`` (never a smaller polygon inside that cone).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

PAPER_FACES = 4  # the paper's inscribed pyramid


@dataclass(frozen=True)
class FrictionCone:
    """The inscribed regular polygon cone of the module text (``faces`` a multiple of 4)."""

    mu: float
    faces: int = PAPER_FACES

    def __post_init__(self) -> None:
        if not self.mu > 0.0:
            raise ValueError(f"friction coefficient {self.mu} is not positive")
        if self.faces < PAPER_FACES or self.faces % 4:
            raise ValueError(
                f"friction_faces = {self.faces}: use a multiple of 4 (4 is the paper's "
                "pyramid, 8 keeps 92 % of the cone), so that faces stand normal to x and y"
            )

    @cached_property
    def normals(self) -> np.ndarray:
        """(faces, 2): the unit face normals, in opposite pairs (+x, -x, +y, -y for 4);
        entries that are 0 in exact arithmetic are exact (cos 0 and sin pi/2 are 1 exactly)."""
        out = []
        for i in range(self.faces // 2):
            a = 2.0 * math.pi * i / self.faces
            n = np.array([math.cos(a), math.sin(a)])
            n[np.abs(n) < 1e-12] = 0.0  # cos(pi/2) is 6e-17 in floating point
            out += [n, -n + 0.0]  # + 0.0: no signed zeros in the rows
        return np.array(out)

    @cached_property
    def c(self) -> float:
        """mu cos(pi / faces): the polygon's inradius per newton of f_z, which is also the
        largest |f_x| (or |f_y|) it allows per newton of f_z (faces stand normal to x, y)."""
        if self.faces == PAPER_FACES:
            return self.mu / math.sqrt(2.0)  # the paper's coefficient, bit for bit
        return self.mu * math.cos(math.pi / self.faces)

    @cached_property
    def rows(self) -> np.ndarray:
        """(faces, 3): the cone rows ``[n_x, n_y, -c] f <= 0`` of one foot."""
        return np.column_stack([self.normals, np.full(self.faces, -self.c)])

    def block(self, feet: int) -> np.ndarray:
        """(faces * feet, 3 * feet): the rows of ``feet`` feet whose forces are stacked
        (f_x, f_y, f_z) per foot, foot by foot."""
        G = np.zeros((self.faces * feet, 3 * feet))
        for j in range(feet):
            G[self.faces * j : self.faces * (j + 1), 3 * j : 3 * j + 3] = self.rows
        return G

    def slacks(self, f: np.ndarray) -> np.ndarray:
        """(..., faces): ``c f_z - n_i . f_xy`` of forces (..., 3), >= 0 inside (N)."""
        return self.c * f[..., 2:3] - f[..., 0:2] @ self.normals.T

    def project_xy(self, fxy: np.ndarray, fz: np.ndarray) -> np.ndarray:
        """The nearest point (Euclidean, f_z held) of the polygon to each f_xy (feet, 2) at
        normal forces fz (feet,) >= 0. For the pyramid that is the clip of each component."""
        lim = self.c * fz
        if self.faces == PAPER_FACES:
            return np.clip(fxy, -lim[:, None], lim[:, None])
        out = fxy.copy()
        half = lim * math.tan(math.pi / self.faces)  # half the length of a face
        tangents = self.normals @ np.array([[0.0, 1.0], [-1.0, 0.0]])  # normals turned +90°
        outside = np.any(fxy @ self.normals.T > lim[:, None], axis=1)
        for j in np.flatnonzero(outside):
            # outside: the nearest point lies on a face (segment); take the nearest of them
            s = np.clip(tangents @ fxy[j], -half[j], half[j])
            cand = lim[j] * self.normals + s[:, None] * tangents
            out[j] = cand[np.argmin(np.sum((cand - fxy[j]) ** 2, axis=1))]
        return out

    def axis_cap_N(self, weight_N: float) -> float:
        """The largest total horizontal force on one axis (N) the cone lets feet carrying
        ``weight_N`` push: c times the weight."""
        return self.c * weight_N
