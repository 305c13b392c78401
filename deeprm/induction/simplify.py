"""Make a learnt RM read like a drawn one, without changing how it classifies any example.

The solver's first model fitting the examples is minimal in states but may carry edges no
trace ever takes and formulas with needless literals. :func:`simplify` removes, in a fixed
order (so the result is deterministic):

1. every edge that no example traversal takes (the examples cannot tell it is needed; an
   unseen label then leaves the state unchanged, the RM default);
2. literal by literal, negations first, whatever keeps the RM deterministic and every goal
   trace accepted and every incomplete trace rejected.
"""

from __future__ import annotations

from dataclasses import replace

from deeprm.induction.tree import PrefixTree
from deeprm.rm import RewardMachine, RMError
from deeprm.rm.machine import Edge


def used_edges(rm: RewardMachine, tree: PrefixTree) -> set[tuple[str, str]]:
    """``(src, dst)`` of the edges some tree transition takes."""
    st = tree.states(rm)
    return {(st[tree.parent[c]], st[c]) for c in range(1, tree.n_nodes)
            if st[c] != st[tree.parent[c]]}


def simplify(rm: RewardMachine, tree: PrefixTree) -> RewardMachine:
    used = used_edges(rm, tree)
    edges = [e for e in rm.edges if (e.src, e.dst) in used]
    rm = replace(rm, edges=tuple(edges))
    for i in range(len(edges)):
        literals = sorted(edges[i].formula, key=lambda lit: (not lit.startswith("!"), lit))
        for lit in literals:
            formula = tuple(x for x in edges[i].formula if x != lit)
            if not any(not x.startswith("!") for x in formula):
                continue  # an edge keeps at least one positive literal
            trial = edges[:i] + [Edge(edges[i].src, edges[i].dst, formula)] + edges[i + 1 :]
            try:
                candidate = replace(rm, edges=tuple(trial))
            except RMError:  # no longer deterministic
                continue
            if not tree.misclassified(candidate):
                edges, rm = trial, candidate
    return rm
