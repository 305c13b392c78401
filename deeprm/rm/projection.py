"""Projection of a team RM onto one agent's propositions (Neary et al., 2021, Sec. 4).

Agent i observes only its local propositions P_i. Projecting the team RM M onto P_i:

1. An edge whose formula has no positive literal in P_i is invisible to the agent: the states it
   links are merged (union-find), as the agent cannot tell them apart.
2. Visible edges keep their formula restricted to P_i; between the merged classes they form an
   automaton over the events of P_i that may be non-deterministic.
3. It is determinised by the subset construction over event labels (the singletons of P_i; the
   team RMs are event RMs): on event e a set of classes moves to the set of e-successors of its
   members, or stays put if no member has an e-edge. A set is accepting when it contains the
   class of uA; accepting sets are absorbing.
4. The result is minimised (partition refinement), its states renamed u0 ... u(n-2), uA in
   breadth-first order from u0, and its edges written with the negations rule of
   :mod:`deeprm.rm.events`.
"""

from __future__ import annotations

from collections.abc import Sequence

from deeprm.rm.errors import RMError, unknown
from deeprm.rm.events import build_event_rm, require_event_rm
from deeprm.rm.machine import RewardMachine


def project(rm: RewardMachine, local_props: Sequence[str]) -> RewardMachine:
    """The projection of the event RM ``rm`` onto ``local_props`` (see the module docstring).

    The result's propositions are ``local_props``, in that order.
    """
    require_event_rm(rm, "project")
    local = tuple(dict.fromkeys(local_props))
    for p in local:
        if p not in rm.propositions:
            raise RMError(f"project: {unknown('proposition', p, rm.propositions)}")
    parent = {u: u for u in rm.states}

    def find(u: str) -> str:
        while parent[u] != u:
            parent[u] = parent[parent[u]]
            u = parent[u]
        return u

    visible = []
    for edge in rm.edges:
        (event,) = edge.positives
        if event in local:
            visible.append((edge.src, event, edge.dst))
        else:
            parent[find(edge.src)] = find(edge.dst)
    moves: dict[tuple[str, str], set[str]] = {}
    for src, event, dst in visible:
        moves.setdefault((find(src), event), set()).add(find(dst))
    final_class = find(rm.uA)

    def successor(subset: frozenset[str], event: str) -> frozenset[str] | None:
        targets = set().union(*(moves.get((c, event), ()) for c in subset))
        return frozenset(targets) if targets else None

    return build_event_rm(
        local,
        frozenset((find(rm.u0),)),
        successor,
        lambda subset: final_class in subset,
        minimise=True,
    )
