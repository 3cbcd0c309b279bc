"""What every command module shares: the consoles and the one-line user error (exit code 2)."""

from __future__ import annotations

import typer
from rich.console import Console

__all__ = ["err", "invocation", "out"]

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


def invocation(ctx: typer.Context) -> str:
    """The running command as a user would type it: ``robustgait``, the command's name, and
    every argument and option it was given (those left at their defaults left out)."""
    import shlex

    words = ["robustgait", *ctx.command_path.split()[1:]]
    for p in ctx.command.params:
        source = ctx.get_parameter_source(p.name)
        if source is None or source.name == "DEFAULT":
            continue
        v = ctx.params[p.name]
        if p.param_type_name == "argument":
            words += [str(x) for x in v] if isinstance(v, list | tuple) else [str(v)]
        elif getattr(p, "is_flag", False):
            words += [p.opts[0]] if v else p.secondary_opts[:1]
        elif getattr(p, "multiple", False):
            for x in v:
                words += [p.opts[0], str(x)]
        else:
            words += [p.opts[0], str(v)]
    return shlex.join(words)


def _fail(msg: str) -> None:
    err.print(f"error: {msg}", soft_wrap=True)
    raise typer.Exit(2)
