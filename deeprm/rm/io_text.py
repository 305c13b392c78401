"""The readable text format: four header lines, then one edge a line.

::

    # ThreeButtons, agent A2 (comments run from '#' to the end of the line)
    propositions: by bg a2br a2lr br
    states: u0 u1 u2 u3 uA
    initial: u0
    final: uA
    u0 -> u1 : by
    u3 -> u2 : a2lr & !br

Each header (``propositions``, ``states``, ``initial``, ``final``) appears exactly once, in any
order, before or among the edges; names are separated by spaces or commas. An edge line is
``src -> dst : formula``, the formula a conjunction of literals ``p`` / ``!p`` joined by ``&``.
"""

from __future__ import annotations

import re

from deeprm.rm.errors import RMError, text_lines
from deeprm.rm.machine import Edge, RewardMachine

HEADERS = ("propositions", "states", "initial", "final")
_EDGE_RE = re.compile(r"(?P<src>[^\s:>-]+)\s*->\s*(?P<dst>[^\s:]+)\s*:(?P<formula>.*)\Z")
_HEADER_RE = re.compile(r"(?P<key>\w+)\s*:(?P<values>.*)\Z")


def to_text(rm: RewardMachine) -> str:
    """The RM in the text format (what ``str(rm)`` gives: the machine renders itself)."""
    return str(rm)


def from_text(text: str, source: str | None = None) -> RewardMachine:
    """Parse the text format; every problem is one RMError naming ``source`` and the line."""
    headers: dict[str, tuple[int, list[str]]] = {}
    edges: list[tuple[int, Edge]] = []
    for lineno, raw in enumerate(text_lines(text), 1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        try:
            if "->" in line:
                edges.append((lineno, _parse_edge(line)))
            else:
                key, values = _parse_header(line)
                if key in headers:
                    raise RMError(f"second '{key}:' line (the first is line {headers[key][0]})")
                headers[key] = (lineno, values)
        except RMError as err:
            raise err.located(source, lineno) from None
    for key in HEADERS:
        if key not in headers:
            raise RMError(f"missing '{key}:' line", source=source)
    for key in ("initial", "final"):
        lineno, values = headers[key]
        if len(values) != 1:
            raise RMError(f"'{key}:' needs exactly one state", source=source, line=lineno)
    try:
        return RewardMachine(
            tuple(headers["propositions"][1]),
            tuple(headers["states"][1]),
            headers["initial"][1][0],
            headers["final"][1][0],
            tuple(edge for _, edge in edges),
        )
    except RMError as err:
        lines = [n for n, edge in edges if edge in err.edges]
        if not lines and err.field in headers:
            lines = [headers[err.field][0]]
        raise err.located(source, max(lines, default=None)) from None


def _parse_edge(line: str) -> Edge:
    match = _EDGE_RE.match(line)
    if not match:
        raise RMError(f"expected 'src -> dst : formula', got {line!r}")
    return Edge(match["src"], match["dst"], match["formula"])


def _parse_header(line: str) -> tuple[str, list[str]]:
    match = _HEADER_RE.match(line)
    if not match:
        raise RMError(f"expected 'key: values' or 'src -> dst : formula', got {line!r}")
    key = match["key"]
    if key not in HEADERS:
        raise RMError(f"unknown header {key!r} (expected one of: {', '.join(HEADERS)})")
    return key, [v for v in re.split(r"[\s,]+", match["values"].strip()) if v]
