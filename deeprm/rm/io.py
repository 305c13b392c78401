"""Reading and writing RM files, whatever their format.

:func:`load` / :func:`loads` tell the format from the content, not the file name: a document
starting with ``{`` or ``[`` is JSON (:mod:`deeprm.rm.io_json`), one whose first line (comments
aside) is a bare integer is the original project's format (:mod:`deeprm.rm.io_original`), any
other JSON value (``null``, a string) is JSON of the wrong shape, anything else is the text
format (:mod:`deeprm.rm.io_text`). An RM whose final state cannot be reached from its initial
state loads, with an :class:`~deeprm.rm.errors.RMWarning` that says so. :func:`save` picks the
format from the extension: ``.json`` JSON, ``.orig`` original, ``.dot``/``.gv`` DOT (export
only), anything else (``.rm``, ``.txt``) text. Writes are atomic: the file is written next to
its destination and moved into place, so a crash never leaves a half-written file.
"""

from __future__ import annotations

import json
import os
import tempfile
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Literal

from deeprm.rm.dot import to_dot
from deeprm.rm.errors import RMError, RMWarning, read_text, undecodable
from deeprm.rm.io_json import from_json, to_json
from deeprm.rm.io_original import from_original, is_original, to_original
from deeprm.rm.io_text import from_text, to_text
from deeprm.rm.machine import RewardMachine

Format = Literal["json", "text", "original", "dot"]
_BY_SUFFIX: dict[str, Format] = {".json": "json", ".orig": "original", ".dot": "dot", ".gv": "dot"}


def detect_format(text: str) -> Literal["json", "text", "original"]:
    """The format of an RM document, told from its content (see the module docstring)."""
    if text.lstrip().startswith(("{", "[")):
        return "json"
    if is_original(text):
        return "original"
    return "json" if _json_value(text) else "text"


def _json_value(text: str) -> bool:
    """Whether ``text`` is one JSON value (``null``, ``"..."``, ``1.5``): never a text RM."""
    try:
        json.loads(text)
    except (ValueError, RecursionError):
        return False
    return True


def loads(
    text: str, source: str | None = None, propositions: Sequence[str] | None = None
) -> RewardMachine:
    """Parse an RM document of any format. ``propositions`` fixes the proposition set (and
    order) of the result; it must include every proposition the document uses."""
    fmt = detect_format(text)
    if fmt == "original":
        rm = from_original(text, propositions=propositions, source=source)
    else:
        rm = from_json(text, source=source) if fmt == "json" else from_text(text, source=source)
        if propositions is not None:
            try:
                rm = rm.with_propositions(propositions)
            except RMError as err:
                raise err.located(source) from None
    _warn_if_final_unreachable(rm, source)
    return rm


def _warn_if_final_unreachable(rm: RewardMachine, source: str | None) -> None:
    """An RMWarning when no path of edges leads from u0 to uA (every edge's formula holds
    for some label, so this is exactly when no trace is a goal trace)."""
    seen, todo = {rm.u0}, [rm.u0]
    while todo:
        for edge in rm.outgoing(todo.pop()):
            if edge.dst not in seen:
                seen.add(edge.dst)
                todo.append(edge.dst)
    if rm.uA in seen:
        return
    reached = " ".join(s for s in rm.states if s in seen)
    warnings.warn(f"{source or '<rm>'}: the final state {rm.uA} cannot be reached from the "
                  f"initial state {rm.u0} (it reaches only {reached}): no trace is a goal "
                  "trace of this RM", RMWarning, stacklevel=3)


def load(path: str | os.PathLike[str], propositions: Sequence[str] | None = None) -> RewardMachine:
    """Read an RM file of any format (errors name the file and line)."""
    try:
        data = Path(path).read_bytes()
    except OSError as err:
        raise RMError(f"cannot read: {err.strerror or err}", source=str(path)) from None
    try:
        text = read_text(data)
    except UnicodeDecodeError as err:
        line, col, byte = undecodable(data, err)
        raise RMError(f"not UTF-8 text ({byte} at column {col})", source=str(path),
                      line=line) from None
    return loads(text, source=str(path), propositions=propositions)


def dumps(rm: RewardMachine, fmt: Format = "text") -> str:
    """The RM as a document in ``fmt``."""
    writers = {"json": to_json, "text": to_text, "original": to_original, "dot": to_dot}
    if fmt not in writers:
        raise RMError(f"unknown format {fmt!r} (expected one of: {', '.join(writers)})")
    return writers[fmt](rm)


def save(rm: RewardMachine, path: str | os.PathLike[str], fmt: Format | None = None) -> None:
    """Write ``rm`` to ``path`` atomically, in ``fmt`` or the format its extension names."""
    path = Path(path)
    text = dumps(rm, fmt or _BY_SUFFIX.get(path.suffix.lower(), "text"))
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, _file_mode(path))  # mkstemp creates 0600; give the usual permissions
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _file_mode(path: Path) -> int:
    """The mode of the existing file, else what a plain ``open(path, "w")`` would give."""
    try:
        return path.stat().st_mode & 0o777
    except FileNotFoundError:
        umask = os.umask(0)
        os.umask(umask)
        return 0o666 & ~umask
