"""Synthetic induction problems: random minimal RMs and label-level walks through an RM.

* :func:`random_rm`: a random minimal event RM (one positive literal per edge) with ``n``
  states over ``k`` propositions, every state reachable from u0 and able to reach uA.
* :func:`rm_walk_traces`: goal and incomplete traces of a given RM, from random walks whose
  labels are sometimes steered along an outgoing edge.

Both are deterministic given their seed. Also available from :mod:`deeprm.envs.collect`.
"""

from __future__ import annotations

import random
from dataclasses import replace

from deeprm.induction.traces import Label, TraceSet
from deeprm.rm import RewardMachine, equivalent, from_event_transitions

MAX_OUT = 3  # most outgoing edges of a random RM's state
MAX_TRIES = 1000


def random_rm(n_states: int, n_props: int, seed: int) -> RewardMachine:
    """A random minimal event RM: states ``u0 .. u{n-2}, uA``, propositions ``p0 ..
    p{k-1}``, 1-3 outgoing edges per non-final state (distinct events, at most one edge
    per (source, target) pair, made deterministic by the negations rule), every state
    reachable from u0 and every state able to reach uA.

    Construction: a random tree from u0 (each state's parent an earlier state) makes every
    state reachable; states that cannot reach uA then get an edge to one that can; a few
    extra random edges follow. Candidates that are not minimal (two states with the same
    goal traces, checked with :func:`~deeprm.rm.equivalent` on single-event labels) are
    discarded and drawn again from the same random stream.
    """
    if n_states < 2:
        raise ValueError(f"an RM needs at least 2 states (u0 and uA), got {n_states}")
    if n_props < 1:
        raise ValueError(f"need at least one proposition, got {n_props}")
    rng = random.Random(seed)
    props = tuple(f"p{i}" for i in range(n_props))
    names = [f"u{i}" for i in range(n_states - 1)] + ["uA"]
    for _ in range(MAX_TRIES):
        rm = _candidate(rng, names, props)
        if rm is not None and is_minimal(rm):
            return rm
    raise ValueError(f"no minimal RM with {n_states} states over {n_props} propositions "
                     f"found in {MAX_TRIES} tries (too few propositions?)")


def _candidate(rng: random.Random, names: list[str], props: tuple[str, ...]
               ) -> RewardMachine | None:
    """One random RM as described in :func:`random_rm`, or None if the draw got stuck."""
    n, final = len(names), len(names) - 1
    out: dict[int, dict[int, str]] = {u: {} for u in range(final)}  # src -> dst -> event
    max_out = min(MAX_OUT, len(props))

    def add(src: int, dst: int) -> bool:
        free = [p for p in props if p not in out[src].values()]
        if src == dst or dst in out[src] or len(out[src]) >= max_out or not free:
            return False
        out[src][dst] = rng.choice(free)
        return True

    for v in range(1, n):  # random tree: every state reachable from u0
        parents = [u for u in range(min(v, final)) if len(out[u]) < max_out]
        if not parents or not add(rng.choice(parents), v):
            return None
    while True:  # every state can reach uA
        alive = _co_reachable(out, final)
        dead = [u for u in range(final) if u not in alive]
        if not dead:
            break
        u = rng.choice(dead)
        if not add(u, rng.choice(sorted(alive))):
            return None
    for u in range(final):  # extra edges, up to MAX_OUT per state
        while len(out[u]) < max_out and rng.random() < 0.4:
            add(u, rng.randrange(n))
    transitions = [(names[u], e, names[v]) for u in out for v, e in out[u].items()]
    return from_event_transitions(props, names, names[0], names[final], transitions)


def _co_reachable(out: dict[int, dict[int, str]], final: int) -> set[int]:
    """States from which ``final`` can be reached."""
    alive = {final}
    changed = True
    while changed:
        changed = False
        for u, targets in out.items():
            if u not in alive and alive.intersection(targets):
                alive.add(u)
                changed = True
    return alive


def is_minimal(rm: RewardMachine) -> bool:
    """Whether no two states of ``rm`` have the same goal traces (single-event labels)."""
    plain = [u for u in rm.states if u != rm.uA]
    from_state = {u: replace(rm, u0=u) for u in plain}
    return not any(
        equivalent(from_state[a], from_state[b], labels="events")[0]
        for i, a in enumerate(plain) for b in plain[i + 1:]
    )


def rm_walk_traces(rm: RewardMachine, n: int, *, length: tuple[int, int] = (5, 40),
                   p_goal_bias: float = 0.05, p_empty: float = 0.5,
                   seed: int = 0) -> TraceSet:
    """``n`` random label walks through ``rm`` (de-duplicated in the result).

    Each walk draws a length limit uniformly in ``length`` and then, per step, a label:
    with probability ``p_goal_bias`` the positive literals of a random outgoing edge of the
    current state (which satisfy it: an edge's negated literals never include its positive
    ones), else the empty label with probability ``p_empty``, else a random single
    proposition. A walk that enters uA is a goal trace; one that reaches its length limit
    first is incomplete. Random propositions alone move the RM often (a state has 1-3 of
    the 6-10 events), so the steering is light: with the defaults, the share of goal walks
    on :func:`random_rm` machines over 6-10 propositions was 0.67, 0.54, 0.32, 0.35 and
    0.26 for 4, 6, 8, 10 and 12 states (9 machines each; 0.43 on average).
    """
    lo, hi = length
    if not 1 <= lo <= hi:
        raise ValueError(f"length must be (lo, hi) with 1 <= lo <= hi, got {length}")
    rng = random.Random(seed)
    props = rm.propositions
    out = TraceSet(props)
    empty: Label = frozenset()
    for _ in range(n):
        limit, u, trace = rng.randint(lo, hi), rm.u0, []
        while len(trace) < limit and u != rm.uA:
            edges = rm.outgoing(u)
            r = rng.random()
            if edges and r < p_goal_bias:
                label = rng.choice(edges).positives
            elif r < p_goal_bias + (1.0 - p_goal_bias) * p_empty:
                label = empty
            else:
                label = frozenset((rng.choice(props),))
            trace.append(label)
            u = rm.delta_u(u, label)
        if u == rm.uA:
            out.add_goal(trace)
        else:
            out.add_incomplete(trace)
    return out
