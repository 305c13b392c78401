"""JSON Lines files as runs write them: one ``append`` per row, read back by one ``read_jsonl``.

A process killed while appending leaves at most its last line torn (no final newline, or
JSON cut short). :func:`read_jsonl` drops such a last line, so a killed run's files can be
read and resumed; a bad line anywhere else is damage, reported with the file and line.
"""

from __future__ import annotations

import json
import os
from pathlib import Path


class JsonlError(ValueError):
    """A JSON Lines file with a bad line before its last (the message names file and line)."""


def read_jsonl(path: Path) -> list[dict]:
    """The rows of ``path`` (``[]`` if it does not exist), without a torn last line."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        return []
    except (OSError, UnicodeDecodeError) as e:
        raise JsonlError(f"{path}: cannot read: {e}") from None
    lines = text.split("\n")
    torn = lines.pop()  # "" when the file ends with a newline, as every complete row does
    rows = []
    for lineno, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        try:
            row = json.loads(line)
        except (ValueError, RecursionError) as e:
            raise JsonlError(f"{path}:{lineno}: not a JSON row ({e})") from None
        if not isinstance(row, dict):
            raise JsonlError(f"{path}:{lineno}: expected a JSON object, got {line[:40]}")
        rows.append(row)
    del torn  # a row without its newline was cut short by a kill: never complete
    return rows


def append_jsonl(path: Path, row: dict) -> None:
    """Append ``row`` as one line, in one write, flushed to the OS before returning."""
    data = (json.dumps(row, sort_keys=True) + "\n").encode()
    fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    try:
        os.write(fd, data)
    finally:
        os.close(fd)


def dumps_jsonl(rows: list[dict]) -> str:
    """``rows`` as a JSON Lines file's text, as :func:`append_jsonl` writes them."""
    return "".join(json.dumps(r, sort_keys=True) + "\n" for r in rows)
