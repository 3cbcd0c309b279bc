"""Every exception class of the package is a UserError (one line, exit code 2) or internal."""

from __future__ import annotations

import importlib
import inspect
import pkgutil

import robustgait
from robustgait.errors import UserError

#: Exception classes that are not the user's to fix, each with the reason.
INTERNAL: dict[str, str] = {}


def _exception_classes() -> dict[str, type[BaseException]]:
    out = {}
    for info in pkgutil.walk_packages(robustgait.__path__, "robustgait."):
        if info.name == "robustgait.__main__":
            continue
        mod = importlib.import_module(info.name)
        for _, obj in inspect.getmembers(mod, inspect.isclass):
            if issubclass(obj, BaseException) and obj.__module__ == mod.__name__:
                out[f"{obj.__module__}.{obj.__qualname__}"] = obj
    return out


def test_every_exception_is_a_user_error_or_listed_internal() -> None:
    classes = _exception_classes()
    assert "robustgait.spec.base.SpecError" in classes  # the walk reaches the modules
    wrong = [
        name
        for name, cls in classes.items()
        if not issubclass(cls, UserError) and name not in INTERNAL and cls is not UserError
    ]
    assert not wrong, f"derive from robustgait.errors.UserError or list as internal: {wrong}"
    stale = sorted(set(INTERNAL) - set(classes))
    assert not stale, f"INTERNAL names classes that no longer exist: {stale}"


def test_errors_module_imports_nothing_of_the_package() -> None:
    import robustgait.errors as errors

    src = inspect.getsource(errors)
    assert "import robustgait" not in src and "from robustgait" not in src
