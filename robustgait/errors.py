"""The errors a user can cause or fix: the CLI turns each into one line and exit code 2."""

from __future__ import annotations


class UserError(Exception):
    """Base of every error a user can cause or fix; its message names the cause and the fix.

    The CLI prints the message as one line and exits with code 2. Subclass it (together with
    a builtin such as ``ValueError`` where callers expect one) in the module that raises it.
    """


def user_errors() -> tuple[type[BaseException], ...]:
    """Every error class whose message names the cause and the fix."""
    from pydantic import ValidationError

    from robustgait.analysis.floquet import FloquetError
    from robustgait.analysis.orbit import OrbitError
    from robustgait.artifacts import ArtifactError
    from robustgait.control.mpc import MPCError
    from robustgait.control.wbc import WBCConfigError
    from robustgait.model.a1_names import ModelNameError
    from robustgait.sim.a1 import ModelConfigError
    from robustgait.sim.layered import LayeredConfigError
    from robustgait.sim.terrain import TerrainConfigError
    from robustgait.sim.video import VideoError, ViewerError
    from robustgait.spec import SpecError
    from robustgait.stages.linearize import LinearizeError
    from robustgait.stages.synth import SynthError
    from robustgait.stages.validate import ValidateError
    from robustgait.validation.a1 import A1TrialError
    from robustgait.validation.executors import ExecutorError
    from robustgait.validation.records import CampaignMismatch

    return (
        UserError,
        SpecError,
        ValidationError,
        ArtifactError,
        OrbitError,
        MPCError,
        LinearizeError,
        FloquetError,
        SynthError,
        ValidateError,
        ModelConfigError,
        TerrainConfigError,
        WBCConfigError,
        LayeredConfigError,
        VideoError,
        ViewerError,
        A1TrialError,
        ModelNameError,
        ExecutorError,
        CampaignMismatch,
    )
