"""The one error type of :mod:`deeprm.rm`, and helpers for readable messages.

Every problem with a reward machine (an invalid machine built in code, a bad file, a bad
argument to an RM operation) is raised as :class:`RMError`. Parsers attach where the problem is
(file, line number, or a JSON path) so that a message reads like a compiler's::

    rms/a2.rm:7: unknown state 'u9' (states: u0 u1 u2 u3 uA)
    a.json: edges[2].formula: empty formula
"""

from __future__ import annotations

import difflib
import reprlib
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


class RMWarning(UserWarning):
    """A valid RM that is most likely not what was meant, e.g. one whose final state cannot
    be reached (:func:`deeprm.rm.io.loads` warns of it)."""


_REPR = reprlib.Repr()
_REPR.maxlevel, _REPR.maxstring, _REPR.maxother = 3, 60, 60


def shown(value: object) -> str:
    """A short ``repr`` of a value read from a file, for a message: nested and long values
    are cut (``[[[...]]]``), never a RecursionError or a message of megabytes."""
    return _REPR.repr(value)


def text_lines(text: str) -> list[str]:
    r"""The lines of a file's text as editors number them: split at ``\n``, ``\r\n`` and
    ``\r`` only (``str.splitlines`` also splits at form feeds, U+2028 and more)."""
    return text.replace("\r\n", "\n").replace("\r", "\n").split("\n")


def read_text(data: bytes) -> str:
    """A file's bytes as text, as ``open(path)`` with UTF-8 reads it (universal newlines);
    a :class:`UnicodeDecodeError` if they are not UTF-8 (:func:`undecodable` says where)."""
    return data.decode("utf-8").replace("\r\n", "\n").replace("\r", "\n")


def undecodable(data: bytes, err: UnicodeDecodeError) -> tuple[int, int, str]:
    """``(line, column, "byte 0xe9")``: where ``data`` stops being UTF-8 (1-based, lines as
    :func:`text_lines` numbers them, the column in bytes)."""
    head = data[: err.start]
    line = head.replace(b"\r\n", b"\n").replace(b"\r", b"\n").count(b"\n") + 1
    column = len(head) - max(head.rfind(b"\n"), head.rfind(b"\r"))
    return line, column, f"byte {data[err.start]:#04x}"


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
