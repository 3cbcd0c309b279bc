"""The nominal MPC's design variables that the ``tune`` stage chooses, and their search vector."""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, replace

import numpy as np

#: The continuous variables of a search vector: log10 of the Q entries, then the Raibert gain.
VARIABLES = ("log10_q_r", "log10_q_v", "log10_q_att", "log10_q_w", "raibert_gain_s")
#: Q_diag rows each weight sets: r_x, r_y; rdot_x, rdot_y; roll, pitch, yaw; omega.
Q_ROWS = {"q_r": (0, 1), "q_v": (3, 4), "q_att": (6, 7, 8), "q_w": (9, 10, 11)}


@dataclass(frozen=True)
class Design:
    """One nominal MPC design (eq. 5's Q entries, the reference, Raibert's gain, the cone)."""

    position_reference: str  # "absolute" or "reanchored"
    q_r: float  # Q on the horizontal position error (no effect when re-anchored)
    q_v: float  # Q on the horizontal velocity error
    q_att: float  # Q on roll, pitch, yaw
    q_w: float  # Q on the body angular velocity
    raibert_gain_s: float  # k_v of Raibert's rule (s)
    friction_mu: float  # the MPC's friction coefficient (inscribed pyramid)

    def free(self, fixed: tuple[str, ...] = ()) -> tuple[str, ...]:
        """The variables a search moves: all of :data:`VARIABLES` but ``fixed`` (held at the
        spec's value); a re-anchored MPC sees no position error, so its ``q_r`` would do
        nothing and is not searched either."""
        skip = set(fixed) | ({"log10_q_r"} if self.position_reference == "reanchored" else set())
        return tuple(v for v in VARIABLES if v not in skip)

    def vector(self, names: tuple[str, ...] | None = None) -> np.ndarray:
        """The search vector of ``names`` (default :meth:`free`)."""
        vals = {
            "log10_q_r": np.log10(self.q_r),
            "log10_q_v": np.log10(self.q_v),
            "log10_q_att": np.log10(self.q_att),
            "log10_q_w": np.log10(self.q_w),
            "raibert_gain_s": self.raibert_gain_s,
        }
        return np.array([vals[v] for v in (self.free() if names is None else names)])

    def with_vector(self, x: np.ndarray, names: tuple[str, ...] | None = None) -> Design:
        """The design at search vector ``x`` over ``names`` (default :meth:`free`), rounded to
        6 significant digits, so that equal designs hash equally."""
        upd: dict[str, float] = {}
        names = self.free() if names is None else names
        for name, val in zip(names, np.asarray(x, dtype=float), strict=True):
            if name.startswith("log10_"):
                upd[name.removeprefix("log10_")] = float(f"{10.0**val:.6g}")
            else:
                upd[name] = float(f"{val:.6g}")
        return replace(self, **upd)

    def q_diag(self, start: tuple[float, ...]) -> list[float]:
        """``start`` (12 entries) with this design's entries set."""
        Q = list(start)
        for field, rows in Q_ROWS.items():
            for i in rows:
                Q[i] = getattr(self, field)
        return Q

    def as_dict(self) -> dict[str, object]:
        return asdict(self)


def design_key(design: Design, context: str) -> str:
    """The cache key of an evaluation: the design and everything else it depends on
    (``context``, canonical JSON of the rest of the spec that the evaluation reads)."""
    text = json.dumps({"design": design.as_dict(), "context": context}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()
