"""Language equivalence of two RMs, with a shortest distinguishing trace.

Two RMs are equivalent when they have the same goal traces. Since both uA are absorbing and
accepting, it suffices to search the product (u_a, u_b) breadth-first from (u0_a, u0_b) for a
pair where exactly one side is in its uA; the path there is a shortest trace accepted by one RM
and not the other.

``labels="all"`` ranges over every label (subset of the propositions). Only the propositions in
the formulas leaving the two current states matter there, so the search enumerates the minterms
over those k propositions (2**k labels, smallest first), not all of 2**P. ``labels="events"``
uses the paper's assumption of at most one event per step: the singleton labels (the empty label
never moves an RM, so it never distinguishes two).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterator, Sequence
from itertools import combinations
from typing import Literal

from deeprm.rm.errors import RMError
from deeprm.rm.machine import Label, RewardMachine, natural_key

MAX_RELEVANT = 20


def equivalent(
    a: RewardMachine,
    b: RewardMachine,
    propositions: Sequence[str] | None = None,
    labels: Literal["all", "events"] = "all",
) -> tuple[bool, list[Label] | None]:
    """``(True, None)`` if ``a`` and ``b`` have the same goal traces, else ``(False, trace)``
    with a shortest trace that is a goal trace of exactly one of them.

    Labels range over ``propositions`` (default: the union of both RMs' propositions);
    propositions outside it are taken to be always false.
    """
    if labels not in ("all", "events"):
        raise RMError(f"labels must be 'all' or 'events', got {labels!r}")
    if propositions is None:
        propositions = (*a.propositions, *b.propositions)
    props = tuple(dict.fromkeys(propositions))
    allowed = frozenset(props)
    start = (a.u0, b.u0)
    parent: dict[tuple[str, str], tuple[tuple[str, str], Label] | None] = {start: None}
    queue = deque([start])
    while queue:
        pair = queue.popleft()
        ua, ub = pair
        if (ua == a.uA) != (ub == b.uA):
            return False, _trace(parent, pair)
        if ua == a.uA:
            continue  # both final: absorbing, nothing more to find
        if labels == "events":
            candidates: Iterator[Label] = (frozenset((p,)) for p in props)
        else:
            candidates = _minterms(a, ua, b, ub, allowed)
        for label in candidates:
            nxt = (a.delta_u(ua, label), b.delta_u(ub, label))
            if nxt not in parent:
                parent[nxt] = (pair, label)
                queue.append(nxt)
    return True, None


def _minterms(
    a: RewardMachine, ua: str, b: RewardMachine, ub: str, allowed: frozenset[str]
) -> Iterator[Label]:
    """Every assignment to the propositions in the formulas leaving ``ua`` and ``ub``."""
    names: set[str] = set()
    for edge in (*a.outgoing(ua), *b.outgoing(ub)):
        names |= edge.positives | edge.negatives
    relevant = sorted(names & allowed, key=natural_key)
    if len(relevant) > MAX_RELEVANT:
        raise RMError(
            f"{len(relevant)} propositions matter at ({ua}, {ub}): too many labels for "
            f"labels='all' (limit {MAX_RELEVANT}); try labels='events'"
        )
    for size in range(len(relevant) + 1):
        for chosen in combinations(relevant, size):
            yield frozenset(chosen)


def _trace(
    parent: dict[tuple[str, str], tuple[tuple[str, str], Label] | None], pair: tuple[str, str]
) -> list[Label]:
    trace: list[Label] = []
    link = parent[pair]
    while link is not None:
        pair, label = link
        trace.append(label)
        link = parent[pair]
    return trace[::-1]
