"""Choosing the nominal MPC's own design by a certified closed-loop norm (the ``tune`` stage).

The robust term of eq. (22) adds a small linear correction to an MPC whose own weights decide
how far a disturbance carries the robot. This package aims the exact linearization (eq. 9,
28-30) and a certified periodic norm at those weights instead: a :class:`Design` (the Q entries
on r, rdot, attitude and omega, the position reference, the Raibert gain and the MPC's friction
coefficient) is evaluated by the H2 norm of the normal MPC's periodic closed loop from the
scaled disturbance force to a survival-aligned output (:mod:`.output`), under the constraints
of :class:`Constraints`, and searched by Nelder-Mead (:mod:`.search`).
"""

from robustgait.analysis.tune.design import Design, design_key
from robustgait.analysis.tune.evaluate import Constraints, Evaluation, evaluate
from robustgait.analysis.tune.output import Budgets, survival_output
from robustgait.analysis.tune.search import SearchSettings, search

__all__ = [
    "Budgets",
    "Constraints",
    "Design",
    "Evaluation",
    "SearchSettings",
    "design_key",
    "evaluate",
    "search",
    "survival_output",
]
