"""QP whole-body controller of the A1 (paper §V, eq. 31–33): records, QP backends, the
controller and its compiled assembly."""

from robustgait.control.wbc.backends import BACKENDS
from robustgait.control.wbc.controller import WholeBodyController
from robustgait.control.wbc.records import (
    WBCConfigError,
    WBCOutput,
    WBCParams,
    WBCStatus,
    WBCTargets,
)

__all__ = [
    "BACKENDS",
    "WBCConfigError",
    "WBCOutput",
    "WBCParams",
    "WBCStatus",
    "WBCTargets",
    "WholeBodyController",
]
