"""The numpy RK4 of the SRB plant (eq. 1), the oracle of the kernel ``srb_rk4``: the loop the
production ``srb_step`` ran before the kernel."""

from __future__ import annotations

import numpy as np

from robustgait.model.srb import SRBParams, cross, srb_rhs


def srb_step_numpy(
    params: SRBParams, x, u, w, feet, dt_s: float, substeps: int
) -> np.ndarray:
    f = u.reshape(4, 3)
    f_contact = f.sum(axis=0)
    pf_sum = cross(feet, f).sum(axis=0)
    f_sum = f_contact + w
    h = dt_s / substeps
    for _ in range(substeps):
        k1 = srb_rhs(params, x, f_sum, f_contact, pf_sum)
        k2 = srb_rhs(params, x + 0.5 * h * k1, f_sum, f_contact, pf_sum)
        k3 = srb_rhs(params, x + 0.5 * h * k2, f_sum, f_contact, pf_sum)
        k4 = srb_rhs(params, x + h * k3, f_sum, f_contact, pf_sum)
        x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return x
