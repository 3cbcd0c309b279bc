"""The errors a user can cause or fix: the CLI turns each into one line and exit code 2."""

from __future__ import annotations


def user_errors() -> tuple[type[BaseException], ...]:
    """Every error class whose message names the cause and the fix."""
    from robustgait.analysis.floquet import FloquetError
    from robustgait.analysis.orbit import OrbitError
    from robustgait.artifacts import ArtifactError
    from robustgait.control.mpc import MPCError
    from robustgait.spec import SpecError
    from robustgait.stages.linearize import LinearizeError
    from robustgait.stages.synth import SynthError

    return (
        SpecError,
        ArtifactError,
        OrbitError,
        MPCError,
        LinearizeError,
        FloquetError,
        SynthError,
    )
