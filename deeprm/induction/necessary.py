"""The necessary-events hypothesis: extra incomplete examples derived from the goal traces.

Algorithm 1 learns the minimal RM that separates the goal traces from the incomplete ones.
When the environment itself forces the order of the events (ThreeButtons: A1 cannot reach G
before the red door opens, red cannot fire before green), every trace the agent can observe
ends with its last event exactly when the sub-task is done, and ``u0 -last event-> uA`` (two
states) already separates them. That RM is correct on every trace, but it leaves the agent a
memoryless policy over its position: it cannot tell "yellow not pressed yet" from "yellow
pressed, waiting for red" in the same cell.

The hypothesis (beyond the paper; ``Config.necessary_events``): an event that occurs in
*every* goal trace seen so far is necessary for the goal. For each such event e and each goal
trace, the trace with every occurrence of e removed is added as incomplete. The minimal RM
consistent with these examples tracks the necessary events in the order they were observed:
on ThreeButtons it is the paper's A1 RM, and the paper's *learnt* A2 RM (Fig. 5: without the
back edge u3 -A2notR-> u2, which no example asks for). The hypothesis is withdrawn for an
event as soon as a goal trace without it arrives (the derived examples are recomputed from
the goal traces at every call, so nothing wrong stays behind).

``Config``'s default ``"shared"`` applies it to the events another agent also owns
(``deeprm.tasks.shared_propositions``): the progress a teammate makes, which the agent's own
observation cannot show. On ThreeButtons that gives A1 the paper's RM, A2
``u0 -by-> u1 -bg-> u2 -br-> uA`` and A3 ``u0 -bg-> u1 -br-> uA``; Rendezvous' learnt RMs
stay as they were (its only shared event, ``r``, is already forced by counterexamples).
``"all"`` (every event; the three-buttons preset) gives the paper's RMs on ThreeButtons (A2
and A3 without their back edges), but on Rendezvous adds states for events a position
already reveals.

Pure functions over :class:`~deeprm.induction.traces.TraceSet`; the observed examples are
never modified.
"""

from __future__ import annotations

from collections.abc import Iterable

from deeprm.induction.traces import Trace, TraceSet


def events(trace: Trace) -> frozenset[str]:
    """Every proposition that occurs somewhere in ``trace``."""
    return frozenset(p for label in trace for p in label)


def necessary_events(goal: Iterable[Trace]) -> frozenset[str]:
    """The propositions that occur in every goal trace (empty if there is none)."""
    common: frozenset[str] | None = None
    for trace in goal:
        common = events(trace) if common is None else common & events(trace)
        if not common:
            break
    return common or frozenset()


def without(trace: Trace, event: str) -> Trace:
    """``trace`` with every occurrence of ``event`` removed (labels left empty dropped)."""
    out = (label - {event} for label in trace)
    return tuple(label for label in out if label)


def derived_incomplete(goal: Iterable[Trace], necessary: frozenset[str]) -> set[Trace]:
    """For every goal trace and necessary event, the trace without that event."""
    return {without(trace, e) for trace in goal for e in sorted(necessary)}


def with_necessary_events(traces: TraceSet, among: Iterable[str] | None = None) -> TraceSet:
    """A copy of ``traces`` with the derived incomplete examples added (module docstring);
    ``among``: only these propositions are candidates (default: all)."""
    necessary = necessary_events(traces.goal)
    if among is not None:
        necessary &= frozenset(among)
    out = traces.copy()  # the incomplete traces' trie copied as it is: no prefix made whole
    out.incomplete.update(derived_incomplete(traces.goal, necessary))
    return out
