"""Reading and writing RM files, whatever their format.

:func:`load` / :func:`loads` tell the format from the content, not the file name: a document
starting with ``{`` is JSON (:mod:`deeprm.rm.io_json`), one whose first line (comments aside) is
a bare integer is the original project's format (:mod:`deeprm.rm.io_original`), anything else
is the text format (:mod:`deeprm.rm.io_text`). :func:`save` picks the format from the
extension: ``.json`` JSON, ``.orig`` original, ``.dot``/``.gv`` DOT (export only), anything
else (``.rm``, ``.txt``) text. Writes are atomic: the file is written next to its destination
and moved into place, so a crash never leaves a half-written file.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Literal

from deeprm.rm.dot import to_dot
from deeprm.rm.errors import RMError
from deeprm.rm.io_json import from_json, to_json
from deeprm.rm.io_original import from_original, is_original, to_original
from deeprm.rm.io_text import from_text, to_text
from deeprm.rm.machine import RewardMachine

Format = Literal["json", "text", "original", "dot"]
_BY_SUFFIX: dict[str, Format] = {".json": "json", ".orig": "original", ".dot": "dot", ".gv": "dot"}


def detect_format(text: str) -> Literal["json", "text", "original"]:
    """The format of an RM document, told from its content (see the module docstring)."""
    if text.lstrip().startswith("{"):
        return "json"
    return "original" if is_original(text) else "text"


def loads(
    text: str, source: str | None = None, propositions: Sequence[str] | None = None
) -> RewardMachine:
    """Parse an RM document of any format. ``propositions`` fixes the proposition set (and
    order) of the result; it must include every proposition the document uses."""
    fmt = detect_format(text)
    if fmt == "original":
        return from_original(text, propositions=propositions, source=source)
    rm = from_json(text, source=source) if fmt == "json" else from_text(text, source=source)
    if propositions is None:
        return rm
    try:
        return rm.with_propositions(propositions)
    except RMError as err:
        raise err.located(source) from None


def load(path: str | os.PathLike[str], propositions: Sequence[str] | None = None) -> RewardMachine:
    """Read an RM file of any format (errors name the file and line)."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        reason = err.strerror if isinstance(err, OSError) and err.strerror else str(err)
        raise RMError(f"cannot read: {reason}", source=str(path)) from None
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
