"""Parallel composition of the agents' local RMs into one team RM (Neary et al., 2021).

The product runs every local RM side by side, synchronised on shared propositions, in event
semantics: on event e, the agents that own e (e is in their local proposition set) move together,
and only if every owner has an e-transition from its current state; otherwise the event leaves
everyone where they are (as in the original's test runs, where a shared event advances an agent
only if every agent owning it observed it). Events nobody owns change nothing.

The reachable product states are explored breadth-first from (u0_1, ..., u0_N); the product is
final when every component is in its uA, and all such states are one absorbing uA. States are
named u0, u1, ... in BFS order and the edges are written with the negations rule of
:mod:`deeprm.rm.events`.
"""

from __future__ import annotations

from collections.abc import Sequence

from deeprm.rm.errors import RMError, name_list
from deeprm.rm.events import build_event_rm, event_successors, require_event_rm
from deeprm.rm.machine import RewardMachine

Product = tuple[str, ...]


def compose(
    rms: Sequence[RewardMachine],
    local_props: Sequence[Sequence[str]],
    propositions: Sequence[str] | None = None,
    minimise: bool = False,
) -> RewardMachine:
    """The parallel composition of event RMs ``rms[i]`` over ``local_props[i]``.

    The result's propositions are ``propositions`` (default: the union of the local sets in order
    of appearance). With ``minimise``, equivalent product states are merged.
    """
    if len(rms) != len(local_props) or not rms:
        raise RMError(
            f"compose needs one proposition set per RM ({len(rms)} RMs, {len(local_props)} sets)"
        )
    for i, (rm, props) in enumerate(zip(rms, local_props, strict=True)):
        require_event_rm(rm, "compose")
        extra = [p for p in rm.propositions if p not in set(props)]
        if extra:
            raise RMError(f"RM {i} uses propositions outside its local set: {name_list(extra)}")
    union = tuple(dict.fromkeys(p for props in local_props for p in props))
    props = union if propositions is None else tuple(propositions)
    missing = [p for p in union if p not in set(props)]
    if missing:
        raise RMError(f"compose: propositions lacks local propositions {name_list(missing)}")
    owners = {e: [i for i, ps in enumerate(local_props) if e in ps] for e in props}
    moves = [event_successors(rm) for rm in rms]
    finals = tuple(rm.uA for rm in rms)

    def successor(state: Product, event: str) -> Product | None:
        agents = owners[event]
        if not agents:
            return None
        nxt = list(state)
        for i in agents:
            target = moves[i].get((state[i], event))
            if target is None:
                return None
            nxt[i] = target
        return tuple(nxt)

    start = tuple(rm.u0 for rm in rms)
    return build_event_rm(props, start, successor, lambda s: s == finals, minimise=minimise)
