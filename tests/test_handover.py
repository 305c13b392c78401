"""The hand-over (deeprm.induction.handover): CaDiCaL's head start on the next count, and
counts after a handed-over one handed over at once; both must learn the same minimal RM."""

from __future__ import annotations

import time

import pytest

import deeprm.induction.handover as handover_module
from deeprm.induction import sat
from deeprm.induction.inducer import Inducer, learn_rm
from deeprm.induction.synthetic import random_rm, rm_walk_traces
from deeprm.induction.traces import misfits
from deeprm.rm import RewardMachine
from deeprm.rm.machine import Edge

# -- CaDiCaL's head start on the next count (Inducer(head_start=...))
TRUTH = random_rm(6, 7, seed=0)
TRACES = rm_walk_traces(TRUTH, 500, seed=0)  # needs all 6 states (README's rand-6-s0)
# an RM with a two-event edge: its walks carry the label {a, b}
PAIR = RewardMachine(("a", "b", "c", "d"), ("u0", "u1", "u2", "uA"), "u0", "uA", (
    Edge("u0", "u1", ("a", "b")), Edge("u1", "u2", ("c",)), Edge("u2", "uA", ("d",))))
PAIR_TRACES = rm_walk_traces(PAIR, 200, p_goal_bias=0.3, seed=0)


@pytest.fixture
def events(monkeypatch) -> list[tuple[str, int]]:
    """In order: ``("start", n)`` as a CaDiCaL subprocess starts on n states,
    ``("helper", n)`` as its helper does (``induction.cubes``; ``.started``: the handles of
    all), and ``("settled", n)`` as LearnRM settles state count n (``learn``'s
    ``on_count``, through :func:`learn`)."""
    out, real_start = EventLog(), handover_module.sat_start

    def start(problem: dict) -> sat.Pending:
        out.append(("helper" if problem.get("helper") else "start", problem["n"]))
        out.started.append(real_start(problem))
        return out.started[-1]

    monkeypatch.setattr(handover_module, "sat_start", start)
    return out


class EventLog(list):
    started: list[sat.Pending]

    def __init__(self) -> None:
        super().__init__()
        self.started = []


def learn(events: EventLog, inducer: Inducer, traces=None):
    """``inducer.learn(traces)``, each settled count logged in ``events``."""
    return inducer.learn(traces, on_count=lambda c: events.append(("settled", c.n_states)))


def handed_over(result) -> list[int]:
    """The state counts a call handed over to a solver on all examples."""
    return [c.n_states for c in result.calls if c.handed_over]


def test_a_head_start_learns_the_same_rm_as_without(events):
    # slice_conflicts=1 hands every count over that the subset does not settle at once
    late = learn(events, Inducer(TRUTH.propositions, slice_conflicts=1, head_start=False),
                 TRACES)
    handed = handed_over(late)
    assert [e for e in events if e[0] == "start"] == [("start", n) for n in handed]
    events[:], events.started[:] = [], []
    early = learn(events, Inducer(TRUTH.propositions, slice_conflicts=1), TRACES)
    assert handed_over(early) == handed and len(handed) >= 2
    assert [c.sat for c in early.calls] == [c.sat for c in late.calls]
    assert early.rm == late.rm and early.rm.n_states == TRUTH.n_states
    # each count after a handed-over one started while that one waited on CaDiCaL
    for n in handed:
        assert ("start", n + 1) in events
        assert events.index(("start", n + 1)) < events.index(("settled", n))
    # and where it was handed over too, the early answer was the one used
    expected = {n for n in handed if n - 1 in handed}
    assert expected and {c.n_states for c in early.calls if c.head_start} == expected
    assert not any(c.head_start for c in late.calls)
    assert all(p.proc.poll() is not None for p in events.started)  # none left running


def test_an_unused_head_start_is_killed_and_changes_nothing(events):
    alone = Inducer(TRUTH.propositions)
    alone.add(TRACES)
    alone.n_states = TRUTH.n_states
    expected = learn(events, alone)
    assert events == [("settled", 6)]  # settled on the subset, no CaDiCaL
    events.clear()
    inducer = Inducer(TRUTH.propositions)
    inducer.add(TRACES)
    inducer.n_states = TRUTH.n_states
    inducer.search.handed_over = TRUTH.n_states - 1  # as if the count before was handed over
    res = learn(events, inducer)
    assert events == [("start", 6), ("settled", 6)]  # started ahead, not needed
    assert not handed_over(res)
    assert events.started[0].proc.poll() is not None  # and killed (or finished)
    assert res.status == "ok" and not res.calls[0].head_start
    assert res.rm == expected.rm


def test_no_head_start_without_cadical_or_for_multi_event_labels(events):
    kw = dict(propositions=TRUTH.propositions, slice_conflicts=1, full_solver="clingo")
    assert learn_rm(TRACES, **kw).status == "ok"
    assert not events.started
    for traces, propositions, options, expected in (
            (TRACES, TRUTH.propositions, {}, True),
            (TRACES, TRUTH.propositions, {"head_start": False}, False),
            (PAIR_TRACES, PAIR.propositions, {}, False)):  # CaDiCaL covers single events
        inducer = Inducer(propositions, **options)
        inducer.add(traces)
        inducer.search.handed_over = 2
        assert handover_module.head_start_due(inducer, 3) is expected, options or propositions


def test_pending_waits_past_a_deadline_until_closed():
    inducer = Inducer(TRUTH.propositions)
    inducer.add(TRACES)
    pending = sat.start({**sat.event_problem(inducer.tree, inducer.propositions), "n": 5})
    try:
        assert pending.result(deadline=0.0) is None
        assert pending.proc.poll() is None  # still at work: the deadline only stops waiting
        answer = pending.result()
        assert answer["sat"] is False  # 5 states cannot fit rand-6-s0's traces
    finally:
        pending.close()
    pending.close()  # idempotent
    assert pending.proc.poll() is not None


def test_learn_keeps_to_its_budget_for_all_counts():
    """A budget far below what the RM needs (rand-10-s1: tens of seconds) ends the call at
    the budget, whatever the machine's speed."""
    truth = random_rm(10, 9, seed=1)
    inducer = Inducer(truth.propositions, slice_conflicts=1)
    inducer.add(rm_walk_traces(truth, 500, seed=1))
    t0 = time.perf_counter()
    res = inducer.learn(budget=0.5)
    assert res.status == "timeout" and res.rm is None
    assert sum(c.seconds for c in res.calls) < 3.0  # the deadline, not the work, ended it
    assert time.perf_counter() - t0 < 10
    with pytest.raises(ValueError, match="budget must be positive"):
        inducer.learn(budget=0)


# -- counts after a handed-over one, handed over at once (Inducer(hand_over_at_once=...))
# slice_conflicts=1 hands over every count that the subset rounds do not settle at once
KW = dict(propositions=TRUTH.propositions, slice_conflicts=1)


def rounds(result) -> list[int]:
    """The state count of every subset round of a call, one entry a round."""
    return [c.n_states for c in result.calls for _ in range(c.subset_rounds)]


def test_counts_after_a_hand_over_skip_the_subset_rounds():
    late = learn_rm(TRACES, hand_over_at_once=False, **KW)
    rounds_before, handed_before = rounds(late), handed_over(late)
    res = learn_rm(TRACES, **KW)
    assert res.status == late.status == "ok"
    assert res.rm.n_states == late.rm.n_states == TRUTH.n_states  # still minimal
    assert misfits(res.rm, TRACES) == ([], [])  # goal traces accepted, incomplete rejected
    first = handed_before[0]
    assert first == handed_over(res)[0]  # the rounds before the first hand-over are as before
    # from the first hand-over on, every count is handed over, and none has subset rounds
    assert handed_over(res) == list(range(first, TRUTH.n_states + 1))
    assert not [n for n in rounds(res) if n > first]
    # without the rule the later counts had subset rounds of their own
    assert [n for n in rounds_before if n > first]
    # the counts below it had the same rounds either way
    assert [n for n in rounds(res) if n <= first] == [n for n in rounds_before if n <= first]


def test_the_same_rm_with_and_without_the_head_start():
    early = learn_rm(TRACES, **KW)
    late = learn_rm(TRACES, head_start=False, **KW)
    assert early.rm == late.rm and [c.sat for c in early.calls] == [c.sat for c in late.calls]
    assert any(c.head_start for c in early.calls)  # the head start's answers were used
    assert not any(c.head_start for c in late.calls)


def test_the_rule_does_not_reach_into_the_next_learn_call():
    inducer = Inducer(TRUTH.propositions, slice_conflicts=1)
    inducer.add(TRACES)
    assert inducer.learn().status == "ok"
    assert inducer.search.handed_over == TRUTH.n_states  # the last count was handed over
    # the next call starts at the count found; make it look as if the count before it
    # had been handed over in an earlier call: the new call still starts with rounds
    inducer.search.handed_over = inducer.n_states - 1
    more = rm_walk_traces(TRUTH, 50, seed=1)  # new traces, consistent with the truth
    res = inducer.learn(more)
    assert res.status == "ok"
    assert rounds(res) and rounds(res)[0] == inducer.n_states
