"""Errors a user can fix, and the one "did you mean" hint of every unknown-name message.

`UsageError` marks a value the user gave (an argument, a name, a file) as the cause: the `mrcap`
command line prints its message on one line and exits with status 2, while any other exception
is a programming error and keeps its traceback. It is a `ValueError`, so validation code that
raised `ValueError` still raises one.

Every "unknown name" message ends with `did_you_mean(name, known)`:
``unknown scenario 'exp3'; did you mean 'exp1'? (known: 'exp1', 'exp2', ...)``.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable


class UsageError(ValueError):
    """A value the user gave is invalid or cannot be used; the message names it."""


def did_you_mean(name: object, known: Iterable[object], *, list_known: bool = False) -> str:
    """The hint that ends a message about the unknown `name`.

    The closest of `known` (case ignored, so `ts` suggests `Ts`) as ``"; did you mean 'x'?"``;
    the known names as ``"; known: 'a', 'b'"`` when none is close, or after the suggestion in
    parentheses with `list_known`.

    Args:
        name: The name that was given.
        known: The names that would have been accepted, in the order to list them.
        list_known: Also list the known names when one is close.
    """
    known = [str(k) for k in known]
    by_lower: dict[str, str] = {}
    for k in known:
        by_lower.setdefault(k.lower(), k)
    close = difflib.get_close_matches(str(name).lower(), list(by_lower), n=1)
    names = ", ".join(repr(k) for k in known)
    if not close:
        return f"; known: {names}"
    hint = f"; did you mean {by_lower[close[0]]!r}?"
    return f"{hint} (known: {names})" if list_known else hint


__all__ = ["UsageError", "did_you_mean"]
