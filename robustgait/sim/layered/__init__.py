"""The layered controller of paper §V (Fig. 1) on the full-order A1: its records
(:mod:`.config`), the swing legs (:mod:`.swing_legs`) and the loop (:mod:`.loop`)."""

from robustgait.sim.layered.config import (
    BASE_TARGETS,
    BaseTarget,
    LayeredConfig,
    LayeredConfigError,
    LoopSettings,
)
from robustgait.sim.layered.loop import TICK_RECORD, TICK_RECORD_SIZE, LayeredLoop

__all__ = [
    "BASE_TARGETS",
    "TICK_RECORD",
    "TICK_RECORD_SIZE",
    "BaseTarget",
    "LayeredConfig",
    "LayeredConfigError",
    "LayeredLoop",
    "LoopSettings",
]
