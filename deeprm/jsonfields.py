"""JSON values checked against dataclass field types (for config files read back).

:func:`fits` says whether a value parsed from JSON can stand for a field annotated ``hint``
(``int``, ``float``, ``bool``, ``str``, ``Path``, ``Literal[...]``, unions with ``None``);
:func:`describe` names the type for an error message. Integers must fit in 64 bits, as
torch holds them.
"""

from __future__ import annotations

import json
import types
import typing
from pathlib import Path
from typing import Literal

INT64 = 2**63


def fits(value: object, hint: object) -> bool:
    """Does the JSON value ``value`` fit the field type ``hint``?"""
    origin = typing.get_origin(hint)
    if origin is Literal:
        return any(value == a and type(value) is type(a) for a in typing.get_args(hint))
    if origin in (typing.Union, types.UnionType):
        return any(fits(value, h) for h in typing.get_args(hint))
    if hint is type(None):
        return value is None
    if hint is Path or hint is str:
        return isinstance(value, str)
    if hint is bool:
        return isinstance(value, bool)
    if hint is int:
        return isinstance(value, int) and not isinstance(value, bool) and \
            -INT64 <= value < INT64
    if hint is float:
        return isinstance(value, float) or (
            isinstance(value, int) and not isinstance(value, bool) and abs(value) < INT64)
    return False


def describe(hint: object) -> str:
    """``hint`` in words: "an integer (64-bit)", "one of "a", "b"", "a number or null"..."""
    if typing.get_origin(hint) is Literal:
        return "one of " + ", ".join(json.dumps(a) for a in typing.get_args(hint))
    args = [a for a in typing.get_args(hint) if a is not type(None)]
    if args:
        return describe(args[0]) + " or null"
    return {int: "an integer (64-bit)", float: "a number", bool: "true or false",
            str: "a string", Path: "a path (a string)"}.get(hint, str(hint))


def convert(value: object, hint: object) -> object:
    """A value that :func:`fits` ``hint``, as the field holds it (paths, floats)."""
    if value is None:
        return None
    if hint is Path or Path in typing.get_args(hint):
        return Path(value)  # type: ignore[arg-type]
    if hint is float:
        return float(value)  # type: ignore[arg-type]
    return value
