"""What every command module shares: the consoles and the one-line user error (exit code 2)."""

from __future__ import annotations

import typer
from rich.console import Console

__all__ = ["err", "out"]

err = Console(stderr=True, highlight=False, markup=False)
out = Console(highlight=False, markup=False)


def _user_errors() -> tuple[type[BaseException], ...]:
    from pydantic import ValidationError

    from robustgait.errors import UserError

    return (UserError, ValidationError)


def _message(exc: BaseException) -> str:
    """One line: a UserError's message, or the first problem of a pydantic ValidationError."""
    errors = getattr(exc, "errors", None)
    if callable(errors) and errors():
        e = errors()[0]
        return f"{'.'.join(str(p) for p in e['loc']) or 'input'}: {e['msg']}"
    return str(exc)


def _fail(msg: str) -> None:
    err.print(f"error: {msg}", soft_wrap=True)
    raise typer.Exit(2)
