"""What every spec section shares: the frozen model base, vector types, the spec error."""

from __future__ import annotations

from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field

from robustgait.errors import UserError

LEG_NAMES = ("FR", "FL", "RR", "RL")


class SpecError(UserError, ValueError):
    """A gait spec that cannot be used; the message is one line naming the field and the fix."""


class _Frozen(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)


Vec3 = Annotated[list[float], Field(min_length=3, max_length=3)]
Vec12 = Annotated[list[float], Field(min_length=12, max_length=12)]
