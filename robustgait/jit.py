"""The one decorator of every compiled kernel: numba's ``njit`` with a self-invalidating cache.

numba's on-disk cache (``cache=True``) keys a kernel on its own source file only: a kernel
that calls a kernel of another file (the MPC's and the WBC's solves call the Cholesky of
:mod:`robustgait.control.dense_kernels`) keeps the callee's old arithmetic, compiled into its
cached machine code, after the callee's file is edited. Here every kernel's cache lives in a
folder named after a hash of the source of *all* kernel modules (every module of the package
that imports this one), so an edit of any kernel module moves every kernel to a fresh, empty
folder and each is recompiled on its first call (``docs/design.md``).

numba reads ``numba.config.CACHE_DIR`` when a dispatcher enables caching, i.e. while the
decorator runs (``UserProvidedCacheLocator``); :func:`kernel` sets it for that moment only,
so other numba users in the process keep their own setting. The folder is
``$NUMBA_CACHE_DIR/<hash>`` when that variable is set, else ``robustgait/__pycache__/numba/
<hash>``; if the folder cannot be written numba falls back to its default locators.

This module is in the bottom layer (beside :mod:`robustgait.errors`): it imports nothing of
the package.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numba

__all__ = ["CACHE_DIR", "KERNEL_MODULE_MARKER", "kernel", "kernel_module_files", "source_hash"]

_PACKAGE = Path(__file__).resolve().parent
KERNEL_MODULE_MARKER = b"from robustgait.jit import"
"""A module whose source contains this text is a kernel module (its source enters the hash)."""


def kernel_module_files(package: Path = _PACKAGE) -> list[Path]:
    """Every module of the package that imports this one, sorted by path."""
    return sorted(p for p in package.rglob("*.py") if KERNEL_MODULE_MARKER in p.read_bytes())


def source_hash(package: Path = _PACKAGE) -> str:
    """Hash (16 hex digits) of the relative path and source of every kernel module."""
    h = hashlib.sha256()
    for path in kernel_module_files(package):
        h.update(path.relative_to(package).as_posix().encode())
        h.update(b"\0")
        h.update(path.read_bytes())
        h.update(b"\0")
    return h.hexdigest()[:16]


CACHE_DIR = os.path.join(
    numba.config.CACHE_DIR or os.path.join(_PACKAGE, "__pycache__", "numba"), source_hash()
)
"""The cache folder of every kernel of this installation's sources."""


def kernel(*args: Any, **kwargs: Any) -> Any:
    """``numba.njit(..., cache=True)`` with the cache in :data:`CACHE_DIR`.

    Use as ``@kernel`` or ``@kernel(signature, ...)`` (the arguments of ``numba.njit``). The
    result is numba's dispatcher itself: calling a kernel costs nothing more than before.
    """
    if len(args) == 1 and callable(args[0]) and not kwargs:
        return kernel()(args[0])

    def decorate(func: Callable[..., Any]) -> Any:
        saved = numba.config.CACHE_DIR
        numba.config.CACHE_DIR = CACHE_DIR
        try:
            return numba.njit(*args, cache=True, **kwargs)(func)
        finally:
            numba.config.CACHE_DIR = saved

    return decorate
