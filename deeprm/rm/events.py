"""Event RMs: machines whose edges each fire on one event, and the rule that makes them
deterministic as formula RMs.

The RMs of Neary et al. (and the ground truth of both tasks) are *event RMs*: every edge is
labelled with a single event and at most one event happens per step. Read as formulas over
label *sets*, a state with two outgoing events is ambiguous: the label ``{a2lr, br}`` satisfies
both ``u3 -a2lr-> u2`` and ``u3 -br-> uA``. **The negations rule** removes the ambiguity without
changing the event semantics: each edge out of a state with several outgoing events also negates
that state's other outgoing events::

    u3 -> u2 : a2lr & !br
    u3 -> uA : br & !a2lr

so a label holding two of them moves nowhere (use sequential mode, see
:mod:`deeprm.rm.machine`, to apply them one after the other). This module is the one place that
rule is written; file import, projection, composition and the ground-truth library all use it.

:func:`build_event_rm` turns any deterministic event automaton (given by a start state and a
successor function) into an RM: breadth-first exploration, optional minimisation, states renamed
``u0, u1, ...`` in BFS order with all accepting states merged into one absorbing ``uA``.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Hashable, Iterable, Sequence
from typing import TypeVar

from deeprm.rm.errors import RMError
from deeprm.rm.machine import Edge, RewardMachine

Transition = tuple[str, str, str]  # (src, event, dst)
H = TypeVar("H", bound=Hashable)


def event_edges(transitions: Iterable[Transition]) -> list[Edge]:
    """Edges for event transitions ``(src, event, dst)`` under the negations rule.

    Self-loops are dropped (staying is implicit). Two transitions from one state on one event
    are an error unless they agree.
    """
    out: dict[str, dict[str, str]] = {}
    for src, event, dst in transitions:
        targets = out.setdefault(src, {})
        if targets.get(event, dst) != dst:
            raise RMError(
                f"two transitions from {src} on {event!r}: to {targets[event]} and to {dst}"
            )
        targets[event] = dst
    edges = []
    for src, targets in out.items():
        moving = {e: d for e, d in targets.items() if d != src}
        for event, dst in moving.items():
            formula = (event,) + tuple("!" + other for other in moving if other != event)
            edges.append(Edge(src, dst, formula))
    return edges


def from_event_transitions(
    propositions: Sequence[str],
    states: Sequence[str],
    u0: str,
    uA: str,
    transitions: Iterable[Transition],
) -> RewardMachine:
    """The RM with the given event transitions, made deterministic by the negations rule."""
    edges = tuple(event_edges(transitions))
    return RewardMachine(tuple(propositions), tuple(states), u0, uA, edges)


def is_event_rm(rm: RewardMachine) -> bool:
    """Whether every edge has exactly one positive literal (so each fires on one event)."""
    return all(len(edge.positives) == 1 for edge in rm.edges)


def require_event_rm(rm: RewardMachine, what: str) -> None:
    """Raise RMError unless ``rm`` is an event RM."""
    for edge in rm.edges:
        if len(edge.positives) != 1:
            raise RMError(
                f"{what} needs an event RM (one positive literal per edge); edge '{edge}' has "
                f"{len(edge.positives)}"
            )


def event_successors(rm: RewardMachine) -> dict[tuple[str, str], str]:
    """``{(u, e): u'}`` for every edge that moves ``u`` on the singleton label ``{e}``."""
    return {
        (edge.src, next(iter(edge.positives))): edge.dst
        for edge in rm.edges
        if len(edge.positives) == 1
    }


def build_event_rm(
    propositions: Sequence[str],
    start: H,
    successor: Callable[[H, str], H | None],
    accepting: Callable[[H], bool],
    minimise: bool = False,
) -> RewardMachine:
    """The RM of a deterministic event automaton explored from ``start``.

    ``successor(q, e)`` is the state after event ``e`` in ``q``, or ``None`` when ``e`` leaves
    ``q`` unchanged. Accepting states are absorbing (not expanded) and all become ``uA``.
    With ``minimise``, equivalent states are merged (Moore partition refinement) first. States
    are named ``u0, u1, ...`` in breadth-first order (events in ``propositions`` order).
    """
    props = tuple(propositions)
    if accepting(start):
        raise RMError("the initial state is accepting, but an RM needs u0 != uA")
    order, delta = _explore(props, start, successor, accepting)
    if minimise:
        order, delta = _minimise(props, order, delta, accepting)
    final = object()  # stands for all accepting states, merged

    def canon(q: Hashable) -> Hashable:
        return final if accepting(q) else q

    plain: list[Hashable] = [order[0]]  # non-accepting states in BFS order
    seen = {order[0]}
    for q in plain:  # grows while iterating: a breadth-first queue
        for e in props:
            t = canon(delta[q][e]) if e in delta[q] else None
            if t is not None and t is not final and t not in seen:
                seen.add(t)
                plain.append(t)
    names = {q: f"u{i}" for i, q in enumerate(plain)}
    names[final] = "uA"
    transitions = [(names[q], e, names[canon(t)]) for q in plain for e, t in delta[q].items()]
    return from_event_transitions(props, [*names.values()], "u0", "uA", transitions)


def _explore(
    props: tuple[str, ...],
    start: H,
    successor: Callable[[H, str], H | None],
    accepting: Callable[[H], bool],
) -> tuple[list[H], dict[H, dict[str, H]]]:
    """Reachable states in BFS order and their moving transitions."""
    order, delta = [start], {start: {}}
    queue = deque([start])
    while queue:
        q = queue.popleft()
        if accepting(q):
            continue
        for e in props:
            t = successor(q, e)
            if t is None or t == q:
                continue
            delta[q][e] = t
            if t not in delta:
                delta[t] = {}
                order.append(t)
                queue.append(t)
    return order, delta


def _minimise(
    props: tuple[str, ...],
    order: list[H],
    delta: dict[H, dict[str, H]],
    accepting: Callable[[H], bool],
) -> tuple[list[Hashable], dict[Hashable, dict[str, Hashable]]]:
    """Quotient by language equivalence (missing transitions are self-loops)."""
    block = {q: int(accepting(q)) for q in order}
    n_blocks = len(set(block.values()))
    while True:
        signature = {q: (block[q], tuple(block[delta[q].get(e, q)] for e in props)) for q in order}
        ids: dict[tuple, int] = {}
        block = {q: ids.setdefault(signature[q], len(ids)) for q in order}
        if len(ids) == n_blocks:
            break
        n_blocks = len(ids)
    rep: dict[int, H] = {}
    for q in order:
        rep.setdefault(block[q], q)
    new_order = [q for q in order if rep[block[q]] == q]
    new_delta = {
        q: {e: rep[block[t]] for e, t in delta[q].items() if block[t] != block[q]}
        for q in new_order
    }
    return new_order, new_delta
