"""The one atomic file writer of the package: artifacts, trial records, figures and JSON.

A file is written to a temporary file in the folder of its target (``.<name>.<random>.tmp``),
flushed to disk (fsync), given the mode the process umask allows, and renamed over the target;
the folder is then fsync'ed, so the rename itself survives a power cut. A reader (or a resumed
campaign after ``kill -9``) therefore sees either the old file whole, the new file whole, or no
file: never a partial one. Temporary files a killed earlier write left for the same target are
removed first (they can never become the target).
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path

__all__ = ["write_atomic", "write_text_atomic"]

#: Mode of a new file before the process umask is applied (what ``open(path, "w")`` uses).
NEW_FILE_MODE = 0o666


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _fsync_path(path: Path, flags: int = os.O_RDONLY) -> None:
    fd = os.open(path, flags)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def write_atomic(path: Path, write: Callable[[Path], object]) -> Path:
    """Write ``path`` atomically: ``write(tmp)`` fills a temporary file beside it, then rename.

    ``write`` receives the temporary path (an existing empty file) and must write the whole
    content there (h5py, ``savefig(..., format=...)``, text). On any exception the temporary
    file is removed, the target is left as it was, and the exception propagates.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    for stale in path.parent.glob(f".{path.name}.*.tmp"):  # left by a killed earlier write
        stale.unlink(missing_ok=True)
    fd, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    tmp = Path(name)
    try:
        write(tmp)
        _fsync_path(tmp)
        os.chmod(tmp, NEW_FILE_MODE & ~_umask())  # mkstemp makes 0600; honour the umask
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    _fsync_path(path.parent)
    return path


def write_text_atomic(path: Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically (:func:`write_atomic`)."""
    return write_atomic(path, lambda tmp: tmp.write_text(text, encoding="utf-8"))
