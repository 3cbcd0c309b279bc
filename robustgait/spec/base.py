"""What every spec section shares: the frozen model base, vector types, the spec error."""

from __future__ import annotations

from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field

from robustgait.errors import UserError

LEG_NAMES = ("FR", "FL", "RR", "RL")


class SpecError(UserError, ValueError):
    """A gait spec that cannot be used; the message is one line naming the field and the fix."""


class _Frozen(BaseModel):
    # allow_inf_nan=False: every float of every section (lists included) must be finite; an
    # inf or NaN passes most bounds checks silently (NaN compares false) or runs as a number.
    model_config = ConfigDict(
        extra="forbid", frozen=True, populate_by_name=True, allow_inf_nan=False
    )


Vec3 = Annotated[list[float], Field(min_length=3, max_length=3)]
Vec12 = Annotated[list[float], Field(min_length=12, max_length=12)]
