"""The project's own MJCF model of the Unitree A1 (:mod:`.params`, :mod:`.mjcf`) and its scenes
(:mod:`.scene`)."""

from robustgait.sim.a1.checks import ModelCheckError
from robustgait.sim.a1.mjcf import a1_mjcf
from robustgait.sim.a1.params import A1Params, LinkInertial, ModelConfigError, Payload
from robustgait.sim.a1.scene import check_scene, load_model, load_scene

__all__ = [
    "A1Params",
    "LinkInertial",
    "ModelCheckError",
    "ModelConfigError",
    "Payload",
    "a1_mjcf",
    "check_scene",
    "load_model",
    "load_scene",
]
