"""Solver answers as RMs: a clingo model of ``rm.lp`` and a CNF model of ``induction.sat``.

Both number the states the same way: u0 is state 0, uA the last (``n - 1``), and the other
states that some edge touches are named u1, u2, ... in increasing order.
"""

from __future__ import annotations

from collections.abc import Sequence

from deeprm.rm import RewardMachine, from_event_transitions
from deeprm.rm.machine import Edge


def state_names(touched: set[int], n: int) -> dict[int, str]:
    """Names for the states 0 .. n-1 that edges touch (u0 always, uA for ``n - 1``), in
    state order, so uA comes last."""
    used = sorted({0} | touched - {n - 1})
    names = {u: f"u{i}" for i, u in enumerate(used)}
    names[n - 1] = "uA"
    return names


def clingo_rm(symbols: list, n: int, propositions: Sequence[str]
              ) -> tuple[RewardMachine, int]:
    """The RM of a model's ``edge/2``, ``pos/3`` and ``neg/3`` atoms, and the example
    traces it violates (``violated/3``: noise mode)."""
    edges, lits, violated = set(), {}, 0
    for s in symbols:
        a = [x.number for x in s.arguments]
        if s.name == "edge":
            edges.add((a[0], a[1]))
        elif s.name in ("pos", "neg"):
            p = propositions[a[2]]
            lits.setdefault((a[0], a[1]), []).append(p if s.name == "pos" else f"!{p}")
        elif s.name == "violated":
            violated += a[1]
    names = state_names({u for e in edges for u in e}, n)
    rm = RewardMachine(
        propositions=tuple(propositions),
        states=tuple(names[u] for u in sorted(names)),
        u0="u0", uA="uA",
        edges=tuple(Edge(names[u], names[v], tuple(lits[(u, v)])) for u, v in sorted(edges)),
    )
    return rm, violated


def event_rm(transitions: list[list[int]], n: int, propositions: Sequence[str]
             ) -> RewardMachine:
    """The RM of a CNF model: ``[u, a, w]`` moves u to w on event ``propositions[a]``
    (negations added for determinism by :func:`~deeprm.rm.from_event_transitions`)."""
    names = state_names({u for t in transitions for u in (t[0], t[2])}, n)
    return from_event_transitions(
        tuple(propositions), tuple(names[u] for u in sorted(names)), "u0", "uA",
        [(names[u], propositions[a], names[w]) for u, a, w in transitions])
