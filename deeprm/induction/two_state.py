"""LearnRM at two states, decided without a solver.

With two states (u0 and uA) the hypothesis space of ``rm.lp`` is small: either no edge, or
one edge ``u0 -phi-> uA`` whose formula ``phi`` is a conjunction of positive literals (a
lone edge out of u0 needs no negation for determinism, and the encoding allows negations
only for that). A prefix-tree node is then in uA exactly when some label on its root path
satisfies ``phi``, i.e. contains every proposition of it. So:

* every incomplete (``reject``) node and all its ancestors stay in u0: ``phi`` is contained
  in none of their labels;
* every goal (``accept``) node has a label on its path that contains ``phi``.

:func:`two_state` searches the formulas by size, smallest first, exactly as clingo's
optimisation ranks them (fewest edges, then fewest literals). It decides the call when the
answer is certain: no formula fits (no two-state RM: unsatisfiable), or exactly one
formula of the smallest size fits (then clingo's optimum is that formula too). When several
smallest formulas tie, it returns None and leaves the choice to clingo, so the RM learnt is
the same with and without this shortcut (and with it, the paper's runs). Most of Algorithm
1's calls start here, and clingo's set-up dominates their time.
"""

from __future__ import annotations

from collections.abc import Sequence
from itertools import combinations

from deeprm.induction.tree import PrefixTree
from deeprm.rm import RewardMachine
from deeprm.rm.machine import Edge

MAX_CANDIDATES = 4096  # formulas tried per size before handing the call to clingo


def two_state(tree: PrefixTree, propositions: Sequence[str]
              ) -> tuple[bool, RewardMachine | None] | None:
    """``(False, None)``: no two-state RM classifies the tree's examples; ``(True, rm)``:
    the unique two-state RM with the fewest edges, then literals; None: undecided here
    (smallest formulas tie, or too many candidates)."""
    props = tuple(propositions)
    parent, via, labels = tree.parent, tree.via, tree.labels
    # labels on the root paths of incomplete traces: phi may be contained in none of them
    blocked: set[int] = set()
    seen: set[int] = set()
    for node in tree.reject:
        while node > 0 and node not in seen:
            seen.add(node)
            blocked.add(via[node])
            node = parent[node]
    # each goal node's labels that could contain phi (those not blocked)
    options = []
    for node in tree.accept:
        ids = set()
        while node > 0:
            ids.add(via[node])
            node = parent[node]
        ids -= blocked
        if not ids:
            return False, None  # every label of this goal trace is on an incomplete one
        options.append(ids)
    if not options:  # no goal trace: the RM without edges (0 edges, the optimum)
        return True, _machine(props, None)
    blocked_labels = [labels[i] for i in blocked]
    base = min(options, key=len)
    for size in range(1, max(len(labels[i]) for i in base) + 1):
        candidates = {frozenset(c) for i in base
                      for c in combinations(labels[i], size)}  # only a unique fit matters
        if len(candidates) > MAX_CANDIDATES:
            return None
        fit = None
        for phi in candidates:
            if any(phi <= lab for lab in blocked_labels) or not all(
                    any(phi <= labels[i] for i in ids) for ids in options):
                continue
            if fit is not None:
                return None  # a tie: clingo chooses
            fit = phi
        if fit is not None:
            return True, _machine(props, fit)
    return False, None


def _machine(props: tuple[str, ...], phi: frozenset[str] | None) -> RewardMachine:
    edge = None if phi is None else Edge("u0", "uA", tuple(phi))  # Edge sorts phi
    return RewardMachine.single_edge(props, edge)
