"""Named tolerances of the Floquet transform (Theorem 2), each with its reason."""

from __future__ import annotations

#: ``≤ RANK_TOL · ‖A_k‖₂``.  Far above rounding of Jacobians from KKT differentiation
#: (~1e-13) and far below any genuine per-step contraction on gait data (≥ ~1e-3).
RANK_TOL = 1e-9
#: A split of the periodic Schur sweep between blocks is accepted when the wrap-around
#: rotation couples them by less than this (backward error of the magnitudes).
SPLIT_TOL = 1e-11
#: Sweeps stop when every log10 magnitude changed by less than this between two sweeps.
LOG_CONV_TOL = 1e-10
#: Subspace iterations stop when ``‖(I - S Sᵀ) S_new‖_F`` is below this ...
SUBSPACE_TOL = 1e-13
#: ... and are rejected (FloquetError) when they end above this.
SUBSPACE_ACCEPT = 1e-8
#: An eigenvalue with Re < 0 and |Im| ≤ this·|λ| counts as lying on the branch cut.
NEG_REAL_TOL = 1.5e-8
#: Largest relative imaginary part of a computed principal root that may be discarded.
IMAG_TOL = 1e-10
#: Fixed seed of the random starting bases (results are deterministic).
SEED = 20240611
