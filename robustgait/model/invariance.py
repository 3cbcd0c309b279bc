"""The horizontal translation symmetry of the template and its invariant coordinates.

The SRB dynamics (eq. 1), Raibert's foothold rule and the friction cones do not depend on where
the robot stands: moving the COM and every foothold by the same horizontal vector ``c`` moves
the whole future by ``c``. Only the MPC's absolute position reference (``Q`` on x, y) breaks
the symmetry. With ``mpc.position_reference = "reanchored"`` the MPC's reference is re-anchored
to the current COM at every sample (:func:`reanchor`): the position error it sees is zero, it
tracks the commanded velocity over the horizon, and the closed loop is exactly invariant,

.. math:: F_k(z + T c) = F_k(z) + T c, \\qquad T = [t_x\\ t_y],

where ``t_x`` (``t_y``) is 1 on the COM's x (y) and on every stance foothold's x (y). The
linearization then satisfies ``A_k T = T`` (two multipliers exactly 1, neutral) and reduces
*exactly* to the quotient coordinates

.. math:: \\zeta = S z = (h, \\dot r, \\Theta, \\omega, p_{front} - r_{xy}, p_{rear} - r_{xy}),

``S A_k = A^{red}_k S`` with ``A^{red}_k = S A_k R`` for any right inverse ``R`` of ``S``
(:func:`reduce_linearization`). A robust law ``v = K Λinv_k S (z - z*_k)`` designed on the
reduced system never feeds back absolute position or absolute footholds (``docs/design.md``,
Trap 22), and its certificate on the reduced system is the certificate of the law as applied
(Trap 23).
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from robustgait.model.srb import NX

PositionReference = Literal["absolute", "reanchored"]

#: Rows of z that are the COM's horizontal position (removed by the reduction).
POSITION_ROWS = (0, 1)
#: max_k ||A_k T - T|| of a translation-invariant loop: complex-step Jacobians are exact, so
#: only rounding (~1e-13) remains; a defect of order one means the MPC is not re-anchored.
SYMMETRY_TOL = 1e-8


def reanchor(x: np.ndarray, stance_xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The MPC's view with its reference re-anchored to the current COM: x~ with zero
    horizontal position error, footholds relative to the COM (any dtype; x (..., 12) and
    stance_xy (..., 2, 2) may carry a leading batch axis)."""
    xr = x.copy()
    xr[..., 0:2] = 0.0
    return xr, stance_xy - x[..., None, 0:2]


def generators(n: int) -> np.ndarray:
    """T (n, 2): the horizontal translations of the COM and of the ``(n - 12) / 2`` footholds."""
    _check_n(n)
    T = np.zeros((n, 2))
    T[0, 0] = T[1, 1] = 1.0
    T[NX::2, 0] = 1.0
    T[NX + 1 :: 2, 1] = 1.0
    return T


def selection(n: int) -> np.ndarray:
    """S ((n - 2), n): z -> zeta, the invariant coordinates (footholds relative to the COM)."""
    _check_n(n)
    keep = [i for i in range(n) if i not in POSITION_ROWS]
    S = np.eye(n)[keep]
    S[NX - 2 :: 2, 0] = -1.0
    S[NX - 1 :: 2, 1] = -1.0
    return S


def lift(n: int) -> np.ndarray:
    """R (n, n - 2): zeta -> z with the COM at the horizontal origin; S R = I, R S + T T_0 = I."""
    _check_n(n)
    keep = [i for i in range(n) if i not in POSITION_ROWS]
    return np.eye(n)[:, keep]


def reduce_linearization(
    A: np.ndarray, B: np.ndarray, E: np.ndarray, C: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float]:
    """The periodic LTV system (9) in invariant coordinates, and how invariant it really is.

    Returns ``S A_k R, S B_k, S E_k, C_k R`` and the symmetry defect ``max_k ||A_k T - T||``
    (zero to rounding for a re-anchored MPC; of order one for absolute tracking, where the
    reduction is not exact and :func:`robustgait.stages.floquet` refuses it).
    """
    n = A.shape[1]
    S, R, T = selection(n), lift(n), generators(n)
    defect = float(np.max(np.abs(A @ T - T)))
    return S @ A @ R, S @ B, S @ E, C @ R, defect


def law_coordinates(
    reanchored: bool, A: np.ndarray, B: np.ndarray, E: np.ndarray, C: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, float]:
    """(A, B, E, C) in the coordinates the robust law acts on, the map S from the linearized
    state to them, and the symmetry defect: the reduced system for a re-anchored MPC, the full
    one (S = I, defect 0) otherwise. Raises ValueError when the loop is not invariant."""
    n = A.shape[1]
    if not reanchored:
        return A, B, E, C, np.eye(n), 0.0
    A_r, B_r, E_r, C_r, defect = reduce_linearization(A, B, E, C)
    if not defect <= SYMMETRY_TOL:
        raise ValueError(
            f"the closed loop is not translation invariant (max ||A_k T - T|| = {defect:.1e})"
        )
    return A_r, B_r, E_r, C_r, selection(n), defect


def state_rows(S: np.ndarray) -> np.ndarray:
    """L (12, n_law): the SRB state x~ as seen in the law's coordinates (x~ = L zeta). For the
    invariant coordinates the horizontal-position rows are zero: the law cannot see them."""
    n_law, n = S.shape
    if n_law == n:
        return np.eye(n)[:NX]
    return lift(n)[:NX]


def _check_n(n: int) -> None:
    if n < NX or (n - NX) % 2:
        raise ValueError(f"state dimension {n}: expected 12 + 2 per stance foothold")
