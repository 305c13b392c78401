"""LearnRM's hand-over at once (``Inducer(hand_over_at_once=True)``, the default): a state
count after one handed over in the same ``learn()`` call goes to the solver on all
examples without subset rounds. The rule must skip exactly those rounds, keep the RM
minimal and fitting, learn the same RM with and without the head start, and not reach
across ``learn()`` calls."""

from __future__ import annotations

from deeprm.induction.collect import random_rm, rm_walk_traces
from deeprm.induction.inducer import Inducer, learn_rm
from deeprm.induction.traces import misfits

TRUTH = random_rm(6, 7, seed=0)
TRACES = rm_walk_traces(TRUTH, 500, seed=0)  # needs all 6 states (README's rand-6-s0)
# slice_conflicts=1 hands over every count that the subset rounds do not settle at once
KW = dict(propositions=TRUTH.propositions, slice_conflicts=1)


def rounds(result) -> list[int]:
    """The state count of every subset round of a call, one entry a round."""
    return [c.n_states for c in result.calls for _ in range(c.subset_rounds)]


def settled(result) -> list[int]:
    """The state counts a call handed over to a solver on all examples."""
    return [c.n_states for c in result.calls if c.handed_over]


def test_counts_after_a_hand_over_skip_the_subset_rounds():
    late = learn_rm(TRACES, hand_over_at_once=False, **KW)
    rounds_before, handed_before = rounds(late), settled(late)
    res = learn_rm(TRACES, **KW)
    assert res.status == late.status == "ok"
    assert res.rm.n_states == late.rm.n_states == TRUTH.n_states  # still minimal
    assert misfits(res.rm, TRACES) == ([], [])  # goal traces accepted, incomplete rejected
    first = handed_before[0]
    assert first == settled(res)[0]  # the rounds before the first hand-over are as before
    # from the first hand-over on, every count is handed over, and none has subset rounds
    assert settled(res) == list(range(first, TRUTH.n_states + 1))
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
