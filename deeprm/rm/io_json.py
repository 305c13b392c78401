"""The JSON format::

    {"propositions": ["by", "bg", "a2br", "a2lr", "br"],
     "states": ["u0", "u1", "u2", "u3", "uA"],
     "initial": "u0",
     "final": "uA",
     "edges": [{"src": "u0", "dst": "u1", "formula": ["by"]},
               {"src": "u3", "dst": "u2", "formula": ["a2lr", "!br"]}]}

All five keys are required and no others are allowed, but one optional note: an RM that
LearnRM found after proving fewer states ran out of time carries ``"proven_minimal": false``
(``python -m deeprm.induction --json``); it is checked to be a boolean and does not change
the RM. :func:`to_json` writes one edge a line,
so that files of large RMs stay readable and diff well.
"""

from __future__ import annotations

import json
from typing import Any

from deeprm.rm.errors import RMError, shown
from deeprm.rm.machine import Edge, RewardMachine

KEYS = ("propositions", "states", "initial", "final", "edges")
EDGE_KEYS = ("src", "dst", "formula")
NOTE = "proven_minimal"  # the one optional key (module docstring)


def to_dict(rm: RewardMachine) -> dict[str, Any]:
    """The RM as plain JSON-able data."""
    return {
        "propositions": list(rm.propositions),
        "states": list(rm.states),
        "initial": rm.u0,
        "final": rm.uA,
        "edges": [{"src": e.src, "dst": e.dst, "formula": list(e.formula)} for e in rm.edges],
    }


def to_json(rm: RewardMachine, proven_minimal: bool = True) -> str:
    """The RM as a JSON document (ends with a newline); ``proven_minimal=False`` adds the
    optional note of an anytime result (module docstring)."""
    data = to_dict(rm)
    head = ",\n".join(f"  {json.dumps(k)}: {json.dumps(data[k])}" for k in KEYS[:-1])
    edges = ",\n".join(f"    {json.dumps(edge)}" for edge in data["edges"])
    body = f'  "edges": [\n{edges}\n  ]' if edges else '  "edges": []'
    note = "" if proven_minimal else f',\n  "{NOTE}": false'
    return "{\n" + head + ",\n" + body + note + "\n}\n"


def from_json(text: str, source: str | None = None) -> RewardMachine:
    """Parse a JSON document; every problem is one RMError naming ``source`` and the place."""
    try:
        data = json.loads(text)
    except json.JSONDecodeError as err:
        raise RMError(
            f"invalid JSON: {err.msg} (column {err.colno})", source=source, line=err.lineno
        ) from None
    except RecursionError:
        raise RMError("invalid JSON: nested too deeply", source=source) from None
    except ValueError as err:  # an integer past int()'s digit limit
        raise RMError(f"invalid JSON: a number too large ({err})", source=source) from None
    if not isinstance(data, dict):
        raise RMError(f"JSON of the wrong shape: expected an object with keys {', '.join(KEYS)}, "
                      f"got {_kind(data)}", source=source)
    try:
        return from_dict(data)
    except RMError as err:
        raise err.located(source) from None


def from_dict(data: Any) -> RewardMachine:
    """Build an RM from the data of a JSON document (see the module docstring)."""
    if isinstance(data, dict) and NOTE in data:
        if not isinstance(data[NOTE], bool):
            raise RMError(f"expected true or false, got {shown(data[NOTE])}", where=NOTE)
        data = {k: v for k, v in data.items() if k != NOTE}
    _expect_keys(data, KEYS, "")
    props = _strings(data["propositions"], "propositions")
    states = _strings(data["states"], "states")
    initial, final = data["initial"], data["final"]
    for key, value in (("initial", initial), ("final", final)):
        if not isinstance(value, str):
            raise RMError(f"expected a state name, got {shown(value)}", where=key)
    if not isinstance(data["edges"], list):
        raise RMError("expected a list of edges", where="edges")
    edges = []
    for i, item in enumerate(data["edges"]):
        where = f"edges[{i}]"
        _expect_keys(item, EDGE_KEYS, where)
        for key in ("src", "dst"):
            if not isinstance(item[key], str):
                raise RMError(f"expected a state name, got {shown(item[key])}",
                              where=f"{where}.{key}")
        formula = _strings(item["formula"], f"{where}.formula")
        try:
            edges.append(Edge(item["src"], item["dst"], tuple(formula)))
        except RMError as err:
            raise err.located(where=f"{where}.formula") from None
    try:
        return RewardMachine(tuple(props), tuple(states), initial, final, tuple(edges))
    except RMError as err:
        hits = [i for i, edge in enumerate(edges) if edge in err.edges]
        where = f"edges[{hits[-1]}]" if hits else err.field
        raise err.located(where=where) from None


def _kind(value: Any) -> str:
    """What a JSON value is, for a message: ``a list``, ``null``, ``the number 3``..."""
    if value is None or isinstance(value, bool):
        return json.dumps(value)
    if isinstance(value, (int, float)):
        return f"the number {shown(value)}"
    if isinstance(value, str):
        return f"the string {shown(value)}"
    return "a list" if isinstance(value, list) else "an object"


def _expect_keys(obj: Any, keys: tuple[str, ...], where: str) -> None:
    if not isinstance(obj, dict):
        raise RMError(f"expected an object with keys {', '.join(keys)}, got {_kind(obj)}",
                      where=where or None)
    prefix = f"{where}." if where else ""
    for key in keys:
        if key not in obj:
            raise RMError(f"missing key {key!r}", where=where or None)
    for key in obj:
        if key not in keys:
            raise RMError(
                f"unknown key {key!r} (expected {', '.join(keys)})", where=f"{prefix}{key}"
            )


def _strings(value: Any, where: str) -> list[str]:
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise RMError("expected a list of strings", where=where)
    return value
