"""The file format of the original project (Neary et al., ``cyrusneary/rm-cooperative-marl``)::

    0 # initial state
    (0, 1, 'by', 0) # Yellow button is pressed
    (3, 2, 'a2lr', 0)
    (3, 4, 'br', 1) # Red button is successfully activated
    (4, 4, 'True', 0) # State 4 is an absorbing state

The first line is the initial state; each further line is ``(u_from, u_to, 'event', reward)``
with an optional ``# comment``. Reward 1 marks the transitions into the terminal state (our uA);
``(u, u, 'True', 0)`` lines only mark absorbing states; an event without a transition leaves the
state unchanged (the original's semantics is event by event, our sequential mode).

**Import** (:func:`from_original`). States are named after their numbers, ``u{n}``, except that
the terminal state becomes ``uA`` and the initial state is always ``u0`` (when the initial state
is some ``k != 0``, it is named u0 and state 0, if present, takes the name ``u{k}``). States are
listed u0 first, then by number, uA last. Events become propositions (in order of first
appearance unless ``propositions`` fixes the set and its order). Event self-loops are dropped
(staying is implicit), and the edges get the negations rule of :mod:`deeprm.rm.events`, so the
imported RM is deterministic also when read over label sets.

**Export** (:func:`to_original`) needs an event RM (one positive literal per edge); negated
literals are dropped, which keeps the event semantics. States are numbered in ``rm.states``
order with u0 as 0 and uA last.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from typing import NoReturn

from deeprm.rm.errors import RMError, shown, text_lines, unknown
from deeprm.rm.events import from_event_transitions, require_event_rm
from deeprm.rm.machine import RewardMachine
from deeprm.rm.names import NAME_RE

_TUPLE_RE = re.compile(  # ASCII digits: \d also takes other scripts' (int() reads those)
    r"\(\s*([0-9]+)\s*,\s*([0-9]+)\s*,\s*(['\"])(?P<event>[^'\"]*)\3\s*,\s*(?P<reward>[^)\s]+)"
    r"\s*\)\Z"
)
_NUMBER_RE = re.compile(r"[0-9]+\Z")  # a state number: ASCII digits (str.isdigit takes '²')
MAX_DIGITS = 9  # digits of a state number (int() refuses past 4300; no RM has 10**9 states)


def is_original(text: str) -> bool:
    """Whether the first non-blank, non-comment line is a bare integer (the initial state)."""
    for raw in text_lines(text):
        line = raw.split("#", 1)[0].strip()
        if line:
            return _NUMBER_RE.match(line) is not None
    return False


def from_original(
    text: str, propositions: Sequence[str] | None = None, source: str | None = None
) -> RewardMachine:
    """Parse an original-format RM file (see the module docstring for the naming rules)."""
    initial: int | None = None
    arcs: list[tuple[int, int, int, str, str]] = []  # (line, src, dst, event, reward)
    seen: dict[tuple[int, str], tuple[int, int]] = {}  # (src, event) -> (dst, line)
    terminal: tuple[int, int] | None = None  # (state, line)
    numbers: set[int] = set()
    for lineno, raw in enumerate(text_lines(text), 1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        if initial is None:
            if not _NUMBER_RE.match(line):
                _fail(
                    f"expected the initial state (an integer) first, got {shown(line)}", source,
                    lineno
                )
            initial = _number(line, source, lineno)
            numbers.add(initial)
            continue
        match = _TUPLE_RE.match(line)
        if not match:
            _fail(f"expected (u_from, u_to, 'event', reward), got {shown(line)}", source,
                  lineno)
        src, dst = _number(match[1], source, lineno), _number(match[2], source, lineno)
        event, reward = match["event"], match["reward"]
        numbers.update((src, dst))
        if reward not in ("0", "1"):
            _fail(f"reward must be 0 or 1, got {reward[:40]}", source, lineno)
        if event == "True":
            if src != dst or reward != "0":
                _fail("'True' may only mark an absorbing state: (u, u, 'True', 0)", source, lineno)
            continue
        if not NAME_RE.match(event):
            _fail(f"invalid event name {shown(event)}", source, lineno)
        if propositions is not None and event not in propositions:
            _fail(unknown("proposition", event, tuple(propositions)), source, lineno)
        if (src, event) in seen and seen[src, event][0] != dst:
            first_dst, first_line = seen[src, event]
            _fail(
                f"state {src} already goes to {first_dst} on {event!r} (line {first_line})",
                source,
                lineno,
            )
        seen[src, event] = (dst, lineno)
        if reward == "1":
            if terminal is not None and terminal[0] != dst:
                _fail(
                    f"reward 1 into state {dst}, but state {terminal[0]} is already the terminal "
                    f"state (line {terminal[1]}); an RM has one final state",
                    source,
                    lineno,
                )
            terminal = (dst, lineno)
        if src != dst:
            arcs.append((lineno, src, dst, event, reward))
    if initial is None:
        _fail("empty file: expected the initial state on the first line", source, None)
    if terminal is None:
        _fail("no transition has reward 1, so there is no terminal state", source, None)
    final = terminal[0]
    if final == initial:
        _fail(f"the initial state {initial} is the terminal state", source, terminal[1])
    for lineno, src, dst, _, reward in arcs:
        if src == final:
            _fail(f"transition out of the terminal state {final}", source, lineno)
        if dst == final and reward != "1":
            _fail(f"transition into the terminal state {final} must have reward 1", source, lineno)
    names = _state_names(numbers, initial, final)
    order = sorted(numbers, key=lambda n: (n != initial, n == final, n))
    if propositions is None:
        propositions = list(dict.fromkeys(arc[3] for arc in arcs))
    try:
        return from_event_transitions(
            propositions,
            [names[n] for n in order],
            names[initial],
            names[final],
            [(names[src], event, names[dst]) for _, src, dst, event, _ in arcs],
        )
    except RMError as err:
        raise err.located(source) from None


def _state_names(numbers: set[int], initial: int, final: int) -> dict[int, str]:
    names = {n: f"u{n}" for n in numbers}
    if initial != 0 and 0 in numbers and final != 0:
        names[0] = f"u{initial}"
    names[initial], names[final] = "u0", "uA"
    return names


def _number(digits: str, source: str | None, line: int) -> int:
    if len(digits) > MAX_DIGITS:
        _fail(f"state number {digits[:12]}... is too large (at most {MAX_DIGITS} digits)",
              source, line)
    return int(digits)


def _fail(message: str, source: str | None, line: int | None) -> NoReturn:
    raise RMError(message, source=source, line=line)


def to_original(rm: RewardMachine) -> str:
    """The event RM in the original format (negated literals dropped)."""
    require_event_rm(rm, "to_original")
    rest = [s for s in rm.states if s not in (rm.u0, rm.uA)]
    number = {s: i for i, s in enumerate([rm.u0, *rest, rm.uA])}
    lines = [f"{number[rm.u0]} # initial state {rm.u0}"]
    for edge in rm.edges:
        (event,) = edge.positives
        reward = int(rm.delta_r(edge.src, edge.dst))
        lines.append(
            f"({number[edge.src]}, {number[edge.dst]}, '{event}', {reward}) # {edge.src} -> "
            f"{edge.dst}"
        )
    a = number[rm.uA]
    lines.append(f"({a}, {a}, 'True', 0) # {rm.uA} is absorbing")
    return "\n".join(lines) + "\n"
