"""The errors a user can cause or fix: the CLI turns each into one line and exit code 2.

This module sits at the bottom layer and imports nothing: every module that raises a
user-fixable error subclasses :class:`UserError` where it raises it, and the CLI catches the
base (and pydantic's ``ValidationError``). ``tests/test_errors.py`` walks the package and
checks that every exception class either derives from it or is listed there as internal.
"""

from __future__ import annotations


class UserError(Exception):
    """Base of every error a user can cause or fix; its message names the cause and the fix.

    The CLI prints the message as one line and exits with code 2. Subclass it (together with
    a builtin such as ``ValueError`` where callers expect one) in the module that raises it.
    """
