"""The one error type of :mod:`deeprm.rm`, and helpers for readable messages.

Every problem with a reward machine (an invalid machine built in code, a bad file, a bad
argument to an RM operation) is raised as :class:`RMError`. Parsers attach where the problem is
(file, line number, or a JSON path) so that a message reads like a compiler's::

    rms/a2.rm:7: unknown state 'u9' (states: u0 u1 u2 u3 uA)
    a.json: edges[2].formula: empty formula
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from deeprm.rm.machine import Edge


class RMError(ValueError):
    """An invalid reward machine, file or argument.

    ``source`` is a file name, ``line`` a 1-based line number, ``where`` a position inside a
    structured file (``"edges[2].formula"``). ``edges`` and ``field`` say which part of a machine a
    construction-time error is about, so that parsers can turn them into a line number.
    """

    def __init__(
        self,
        message: str,
        *,
        source: str | None = None,
        line: int | None = None,
        where: str | None = None,
        edges: tuple[Edge, ...] = (),
        field: str | None = None,
    ) -> None:
        self.message = message
        self.source = source
        self.line = line
        self.where = where
        self.edges = edges
        self.field = field
        super().__init__(str(self))

    def __str__(self) -> str:
        location = self.source or ""
        if self.line is not None:
            location = f"{location}:{self.line}" if location else f"line {self.line}"
        return ": ".join(part for part in (location, self.where, self.message) if part)

    def located(
        self, source: str | None = None, line: int | None = None, where: str | None = None
    ) -> RMError:
        """The same error with a location filled in (existing parts are kept)."""
        return RMError(
            self.message,
            source=self.source or source,
            line=self.line if self.line is not None else line,
            where=self.where or where,
            edges=self.edges,
            field=self.field,
        )


def name_list(names: Iterable[str], limit: int = 12) -> str:
    """``"a b c"``, shortened to the first ``limit`` names and a count."""
    names = list(names)
    if len(names) <= limit:
        return " ".join(names)
    return " ".join(names[:limit]) + f" ... ({len(names)} in all)"


def did_you_mean(name: str, known: Sequence[str]) -> str:
    """``" (did you mean 'by'?)"`` for the closest known name, or ``""``."""
    close = difflib.get_close_matches(name, known, n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def unknown(kind: str, name: str, known: Sequence[str]) -> str:
    """Message for an unknown state or proposition, with a suggestion and the known names."""
    return f"unknown {kind} {name!r}{did_you_mean(name, known)} ({kind}s: {name_list(known)})"
