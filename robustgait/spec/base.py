"""What every spec section shares: the frozen model base, vector types, the spec error."""

from __future__ import annotations

from typing import Annotated, ClassVar

from pydantic import BaseModel, ConfigDict, Field, SerializerFunctionWrapHandler, model_serializer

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
    #: Fields added after artifacts and campaign records existed: the dump leaves each out
    #: while it holds its default, so that every spec that does not use it (the paper's) keeps
    #: the hash it had before the field existed, and its artifacts and campaigns stay valid.
    LATER_FIELDS: ClassVar[tuple[str, ...]] = ()

    @model_serializer(mode="wrap")
    def _omit_later_defaults(self, handler: SerializerFunctionWrapHandler) -> dict:
        data = handler(self)
        for name in self.LATER_FIELDS:
            default = type(self).model_fields[name].get_default(call_default_factory=True)
            if getattr(self, name) == default:
                data.pop(name, None)
        return data


Vec3 = Annotated[list[float], Field(min_length=3, max_length=3)]
Vec12 = Annotated[list[float], Field(min_length=12, max_length=12)]
