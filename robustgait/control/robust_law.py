"""The robust law of eq. (22): u = pi(k, x) + K Lambda_k^{-1} S (z - z*_k).

The orbit z*_k, Lambda_inv, S and K come from ``gait.h5``, ``floquet.h5`` and ``synth.h5``. The
state z is the augmented one of the linearization (footholds included when the exact method was
used), in coordinates that move with the reference; ``S`` maps its error to the coordinates
the gain was synthesized in: the identity (the paper's law on the full state), or, for a
re-anchored MPC, the translation-invariant coordinates of :mod:`robustgait.model.invariance`
(no absolute position, footholds relative to the COM), so the term never pushes toward an
absolute position (``docs/design.md``, Trap 22). The term is phase-locked: k is the gait
sample, ``Lambda_inv`` is indexed modulo the Floquet period and the orbit modulo M. It acts on
stance legs only (trap 7) and, with ``v_max_N``, is scaled down (direction kept) where
it would exceed that size: far from the orbit the linear gain does harm (trap 21); how it
reaches the plant (as a QP cost offset, or added and
projected on the cone) is the caller's choice (:class:`~robustgait.spec.Validate`).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np

from robustgait.control.disturbance_observer import DisturbanceObserver, stance_split
from robustgait.jit import kernel

if TYPE_CHECKING:  # vertex_policy imports the MPC, whose kernels import this module
    from robustgait.control.vertex_policy import VertexNetwork


@kernel
def robust_term(z, k, Z_star, position_feedback, S, use_S, Lambda_inv, K, mask, v_max, use_v_max,
                weight, v):  # fmt: skip
    """Kernel of :meth:`RobustLaw.call_numpy` (eq. 22): v = K Lambda_inv_k S (z - z*_k) masked
    to the stance legs of sample k, scaled down to ``v_max`` (with ``use_v_max``) and then
    multiplied by ``weight``, into ``v`` (12,). ``S`` is used only with ``use_S``."""
    M = mask.shape[0]
    zs, Li, mk = Z_star[k % M], Lambda_inv[k % (Lambda_inv.shape[0] - 1)], mask[k % M]
    n = zs.shape[0]
    dz = np.empty(n)
    for i in range(n):
        dz[i] = z[i] - zs[i]
    if not position_feedback:
        dz[0:3] = 0.0
    e = dz
    if use_S:
        e = np.empty(S.shape[0])
        for r in range(S.shape[0]):
            acc = 0.0
            for c in range(n):
                acc += S[r, c] * dz[c]
            e[r] = acc
    w = np.empty(Li.shape[0])
    for r in range(Li.shape[0]):
        acc = 0.0
        for c in range(e.shape[0]):
            acc += Li[r, c] * e[c]
        w[r] = acc
    peak = 0.0
    for r in range(12):
        acc = 0.0
        for c in range(w.shape[0]):
            acc += K[r, c] * w[c]
        v[r] = acc * mk[r]
        peak = max(peak, abs(v[r]))
    if use_v_max and peak > v_max:
        f = v_max / peak
        for r in range(12):
            v[r] = v[r] * f
    for r in range(12):
        v[r] = v[r] * weight


@dataclass(frozen=True)
class RobustLaw:
    """v_k = K Lambda_inv_k S (z - z*_k), masked to the stance legs of sample k."""

    K: np.ndarray  # (12, m)
    Lambda_inv: np.ndarray  # (P+1, m, n_law)
    Z_star: np.ndarray  # (M+1, n), orbit in moving coordinates
    contact: np.ndarray  # (M, 4) bool
    position_feedback: bool = True
    name: str = "normal"
    v_max_N: float | None = None  # scale v down so that no component exceeds this (N)
    S: np.ndarray | None = None  # (n_law, n) coordinates of the law; None: the identity
    #: With a network, the controller is the RL-based robust MPC (:mod:`~robustgait.control.
    #: vertex_policy`) in place of the normal MPC; its own term K is then zero.
    rmpc: VertexNetwork | None = None
    #: The foothold channel (:mod:`robustgait.analysis.foothold_channel`): (M, 4, n_law), the
    #: touchdown offset of the landing pair predicted from the error at each sample; None: none.
    foothold: np.ndarray | None = None
    foothold_max_m: float | None = None  # each offset component clipped to this (m)
    #: The velocity channel (:mod:`robustgait.analysis.velocity_channel`): K_r (2, m), the
    #: change of the MPC's tracked horizontal velocity, K_r Lambda_inv_k S dz; None: none.
    K_ref: np.ndarray | None = None
    ref_max_mps: float | None = None  # each component clipped to this (m/s)
    #: The disturbance observer (:mod:`robustgait.control.disturbance_observer`): its filter
    #: gain L and clip (N); the MPC predicts with its estimate. None: none.
    observer_gain: float | None = None
    observer_max_N: float = 60.0
    observer_feedforward: float = 0.0  # the share c of the estimate also cancelled on u_0
    observer_innovation_N: float | None = None  # each innovation component clipped (N)
    observer_predicts: bool = True  # the MPC predicts with the estimate (False: lean only)
    #: The lean (:meth:`lean_offset`): each landing foot moved downwind by ``lean_m_per_N``
    #: per newton of the observer's estimate, each component clipped to ``lean_max_m``.
    lean_m_per_N: float | None = None
    lean_max_m: float | tuple[float, float] = 0.15  # or (x, y)

    def __post_init__(self) -> None:
        warm_up()  # compiled (or loaded from numba's cache) before any timed step uses it

    @property
    def M(self) -> int:
        return self.contact.shape[0]

    @property
    def n(self) -> int:
        return self.Z_star.shape[1]

    @classmethod
    def zero(cls, Z_star: np.ndarray, contact: np.ndarray) -> RobustLaw:
        """K = 0: the normal MPC."""
        n = Z_star.shape[1]
        return cls(np.zeros((12, 1)), np.zeros((2, 1, n)), Z_star, contact, True, "normal")

    def digest(self) -> str:
        """sha256 of every field, in declaration order (arrays by dtype, shape and bytes; the
        vertex network by its own digest): names the law a trial record was run with."""
        import hashlib
        from dataclasses import fields

        h = hashlib.sha256()
        for f in fields(self):
            v = getattr(self, f.name)
            h.update(f.name.encode())
            if isinstance(v, np.ndarray):
                a = np.ascontiguousarray(v)
                h.update(f"{a.dtype.str}{a.shape}".encode() + a.tobytes())
            elif v is not None and hasattr(v, "digest"):
                h.update(v.digest().encode())
            else:
                h.update(repr(v).encode())
        return h.hexdigest()

    def error(self, k: int, z: np.ndarray) -> np.ndarray:
        """S (z - z*_k): the error in the law's coordinates."""
        dz = z[: self.n] - self.Z_star[k % self.M]
        if not self.position_feedback:
            dz = dz.copy()
            dz[0:3] = 0.0
        return dz if self.S is None else self.S @ dz

    def reference_offset(self, k: int, z: np.ndarray) -> np.ndarray | None:
        """(2,): the change of the tracked horizontal velocity, K_r Lambda_inv_k S (z - z*_k),
        each component clipped to ``ref_max_mps``; None without a velocity channel."""
        if self.K_ref is None:
            return None
        dv = self.K_ref @ self.floquet(k, z)
        return dv if self.ref_max_mps is None else np.clip(dv, -self.ref_max_mps, self.ref_max_mps)

    @property
    def moves_footholds(self) -> bool:
        """Whether the law moves footholds: a foothold channel (:meth:`touchdown_offset`) or a
        lean (:meth:`lean_offset`)."""
        return self.foothold is not None or self.lean_m_per_N is not None

    def touchdown_offset(self, k: int, z: np.ndarray) -> np.ndarray:
        """(2, 2): the (x, y) offset added to Raibert's footholds of the pair that lands at
        the next touchdown (front leg first), ``foothold_k S (z - z*_k)`` with each component
        clipped to ``foothold_max_m`` (the reach it may use); zeros without a foothold channel.
        The template applies it at the sample before touchdown, the A1 at every re-plan."""
        if self.foothold is None:
            return np.zeros((2, 2))
        dp = self.foothold[k % self.M] @ self.error(k, z)
        if self.foothold_max_m is not None:
            dp = np.clip(dp, -self.foothold_max_m, self.foothold_max_m)
        return dp.reshape(2, 2)

    def lean_offset(self, w_hat: np.ndarray | None) -> np.ndarray:
        """(2, 2): both landing feet moved by ``lean_m_per_N`` times the observer's estimated
        horizontal force, each component clipped to ``lean_max_m`` (one, or (x, y)), added to
        :meth:`touchdown_offset` where that is applied; zeros without a lean. With the gain
        h / (m g) this is the static balance of a sustained force F at the COM height h: the
        ground's reaction -F acts h below the COM, and the weight's moment cancels it when the
        support lies h F / (m g) downwind of the COM (``docs/design.md``, Trap 43)."""
        if self.lean_m_per_N is None or w_hat is None:
            return np.zeros((2, 2))
        lim = np.asarray(self.lean_max_m, dtype=float)
        dp = np.clip(self.lean_m_per_N * w_hat[0:2], -lim, lim)
        return np.tile(dp, (2, 1))

    def mpc_disturbance(self, w_hat: np.ndarray | None) -> np.ndarray | None:
        """The force the MPC's prediction holds: the observer's estimate, or None when the
        law has no observer or uses its estimate only to lean."""
        return w_hat if self.observer_predicts else None

    def observer(self, mass_kg: float) -> DisturbanceObserver | None:
        """A fresh disturbance observer for one trial, or None without one."""
        if self.observer_gain is None:
            return None
        return DisturbanceObserver(
            self.observer_gain, self.observer_max_N, mass_kg, self.observer_innovation_N
        )

    def observer_force(self, k: int, w_hat: np.ndarray) -> np.ndarray:
        """(12,): -c w_hat_xy split equally over the stance legs of sample k, the share
        ``observer_feedforward`` of the estimate cancelled on the first input (added to v)."""
        return self.observer_feedforward * (stance_split(self.contact[k % self.M]) @ w_hat[0:2])

    def floquet(self, k: int, z: np.ndarray) -> np.ndarray:
        """Lambda_inv_k S (z - z*_k): the error in the Floquet coordinates the gains act on."""
        P = self.Lambda_inv.shape[0] - 1
        return self.Lambda_inv[k % P] @ self.error(k, z)

    def raw(self, k: int, z: np.ndarray) -> np.ndarray:
        """K Lambda_inv_k S (z - z*_k) before the stance mask and the size limit."""
        return self.K @ self.floquet(k, z)

    @cached_property
    def _stance_mask(self) -> np.ndarray:
        """(M, 12) bool: the force components of each sample's stance legs."""
        return np.repeat(self.contact, 3, axis=1)

    @cached_property
    def _compiled(self) -> tuple | None:
        """Float64 C-ordered K, Lambda_inv and S for :func:`robust_term`, or None
        (complex arrays: numpy only)."""
        arrays = [self.K, self.Lambda_inv, self.Z_star] + ([] if self.S is None else [self.S])
        if any(np.asarray(a).dtype.kind not in "fiub" for a in arrays):
            return None
        c = [np.ascontiguousarray(a, dtype=float) for a in arrays]
        S = c[3] if self.S is not None else np.zeros((1, 1))
        return c[0], c[1], c[2], S, np.ascontiguousarray(self._stance_mask, dtype=float)

    def __call__(self, k: int, z: np.ndarray, weight: float = 1.0) -> np.ndarray:
        """v_k (12,) at state z, times ``weight`` (the loop's start-up ramp). Compiled
        (:func:`robust_term`) for float64 input; otherwise,
        and as its reference, :meth:`call_numpy`."""
        comp = self._compiled
        if comp is None or z.dtype != np.float64:
            return self.call_numpy(k, z) * weight
        K, Li, Zs, S, mask = comp
        v = np.empty(12)
        use_v_max = self.v_max_N is not None
        robust_term(
            z, k, Zs, self.position_feedback, S, self.S is not None, Li, K, mask,
            self.v_max_N if use_v_max else 0.0, use_v_max, weight, v,
        )  # fmt: skip
        return v

    def call_numpy(self, k: int, z: np.ndarray) -> np.ndarray:
        """:meth:`__call__` in numpy (any dtype); the reference of the compiled term."""
        v = self.raw(k, z)
        v = v * self._stance_mask[k % self.M]
        if self.v_max_N is not None:
            peak = float(np.abs(v).max())
            if peak > self.v_max_N:
                v = v * (self.v_max_N / peak)  # keep the direction, limit the size (trap 21)
        return v


def warm_up() -> None:
    """Compile (or load from the cache) :func:`robust_term` for the types the law passes."""
    z16 = np.zeros(16)
    robust_term(z16, 0, np.zeros((2, 16)), True, np.eye(2), False, np.zeros((2, 1, 16)),
                np.zeros((12, 1)), np.ones((1, 12)), 1.0, True, 1.0, np.zeros(12))  # fmt: skip
