"""Discrete-time Floquet transform of a periodic LTV system (Theorem 2, eq. 10-13).

``transform`` (the driver and the Λ recursion), ``multipliers`` (steps 1-3), ``subspace``
(steps 4-5), ``root`` (step 6), ``monodromy`` (eq. 10, 13), ``records``, ``orthogonal``,
``tolerances``. The input, disturbance and output matrices in Floquet coordinates and the
H_k of eq. (14) live with the polytope, :mod:`robustgait.analysis.polytope`.
"""

from robustgait.analysis.floquet.monodromy import monodromy, rank_profile
from robustgait.analysis.floquet.records import FloquetError, FloquetResult
from robustgait.analysis.floquet.tolerances import RANK_TOL
from robustgait.analysis.floquet.transform import floquet_transform

__all__ = [
    "RANK_TOL",
    "FloquetError",
    "FloquetResult",
    "floquet_transform",
    "monodromy",
    "rank_profile",
]
