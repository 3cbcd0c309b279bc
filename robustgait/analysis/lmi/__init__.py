"""H2- and H-infinity-optimal robust gains by the LMIs of Theorem 3 (eq. 19, 20).

``records`` (vertices, results, input checks), ``scaling`` (the internal scaling), ``blocks``
(the LMI blocks of eq. 19/20), ``vertex_bound`` (the bound of one vertex for fixed ``X, L``),
``synthesize`` (the active-set driver).
"""

from robustgait.analysis.lmi.records import LMIError, Norm, SynthesisResult, Vertex
from robustgait.analysis.lmi.scaling import choose_scaling
from robustgait.analysis.lmi.synthesize import (
    ACTIVE_SET_RTOL,
    CHEAP_CONTROL_GAIN,
    EPS_DEFAULT,
    synthesize,
)
from robustgait.analysis.lmi.vertex_bound import vertex_bound

__all__ = [
    "ACTIVE_SET_RTOL",
    "CHEAP_CONTROL_GAIN",
    "EPS_DEFAULT",
    "LMIError",
    "Norm",
    "SynthesisResult",
    "Vertex",
    "choose_scaling",
    "synthesize",
    "vertex_bound",
]
