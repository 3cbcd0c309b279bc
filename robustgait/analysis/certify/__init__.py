"""A-posteriori certificates for the robust gains of Theorem 3.

Everything here is independent of the LMIs of :mod:`robustgait.analysis.lmi`: the H2 norm comes
from a discrete Lyapunov equation, the H-infinity norm from a frequency sweep of the unit circle
with local refinement, and stability of the periodic closed loop from the spectral radius of the
monodromy ``prod_k (A_k + B_k K Lambda_inv_k)`` (eq. 22 applied to the periodic system (9)).

Conventions (docs/design.md §5.6): the closed loop of a vertex (or of a frozen sample k) is
``xbar+ = (Abar + Bbar K) xbar + Ebar diag(w_scale) w_hat``, ``z = [Cbar; W_v K] xbar``; all norms
are returned *squared*, as in Theorem 3 (``||T||^2 < mu``).

``norms`` (H2 and H-infinity norms of the closed loops), ``periodic`` (every periodic
closed-loop product and spectral radius), ``applied`` (the law as applied), ``certificate``
(the certificate of one gain).
"""

from robustgait.analysis.certify.applied import applied_gains, applied_spectral_radius
from robustgait.analysis.certify.certificate import Certificate, certify
from robustgait.analysis.certify.norms import (
    closed_loop,
    h2_norm_sq,
    hinf_norm_sq,
    stagewise_norms_sq,
    vertex_norms_sq,
)
from robustgait.analysis.certify.periodic import (
    applied_periodic_spectral_radius,
    closed_loop_factors,
    closed_loop_multipliers,
    periodic_product,
    periodic_spectral_radius,
    product_spectral_radius,
    spectral_radius,
)

__all__ = [
    "Certificate",
    "applied_gains",
    "applied_periodic_spectral_radius",
    "applied_spectral_radius",
    "certify",
    "closed_loop",
    "closed_loop_factors",
    "closed_loop_multipliers",
    "h2_norm_sq",
    "hinf_norm_sq",
    "periodic_product",
    "periodic_spectral_radius",
    "product_spectral_radius",
    "spectral_radius",
    "stagewise_norms_sq",
    "vertex_norms_sq",
]
