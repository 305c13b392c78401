"""The necessary-events hypothesis (deeprm/induction/necessary.py)."""

from dataclasses import replace

import pytest

from deeprm.envs.collect import collect_isolated
from deeprm.induction.inducer import learn_rm
from deeprm.induction.necessary import (
    derived_incomplete,
    necessary_events,
    with_necessary_events,
    without,
)
from deeprm.induction.traces import TraceSet, as_trace, misfits
from deeprm.rm import equivalent, from_text, task_rms
from deeprm.tasks import local_propositions, shared_propositions

TB_LOCAL = task_rms("three-buttons", 3)[1]
A2_GOALS = [[["by"], ["bg"], ["a2br"], ["br"]],
            [["by"], ["a2br"], ["a2lr"], ["bg"], ["a2br"], ["br"]]]


def without_back_edges(rm):
    """The paper's RM without its "leaves the red button" back edge (its learnt A2, Fig. 5)."""
    return replace(rm, edges=tuple(e for e in rm.edges
                                   if not {"a2lr", "a3lr"} & set(e.positives)))


def test_necessary_events_are_those_in_every_goal_trace():
    goals = [as_trace(t) for t in A2_GOALS]
    assert necessary_events(goals) == {"by", "bg", "a2br", "br"}  # a2lr only in one
    assert necessary_events([]) == frozenset()
    assert without(goals[1], "a2br") == as_trace([["by"], ["a2lr"], ["bg"], ["br"]])
    assert without(as_trace([["by", "bg"], ["bg"]]), "bg") == as_trace([["by"]])
    derived = derived_incomplete(goals, necessary_events(goals))
    assert len(derived) == 8 and as_trace([["by"], ["bg"], ["a2br"]]) in derived


def test_examples_are_added_not_changed_and_withdrawn_with_a_goal_trace_lacking_one():
    ts = TraceSet()
    for t in A2_GOALS:
        ts.add_goal(t)
    aug = with_necessary_events(ts)
    assert aug.goal == ts.goal and ts.incomplete < aug.incomplete
    assert as_trace([["bg"], ["a2br"], ["br"]]) in aug.incomplete  # "by" is necessary
    assert not aug.goal & aug.incomplete
    ts.add_goal([["bg"], ["a2br"], ["br"]])  # a goal trace without "by": no longer necessary
    again = with_necessary_events(ts)
    assert as_trace([["bg"], ["a2br"], ["br"]]) in again.goal
    assert not again.goal & again.incomplete


def chain(props, events):
    """``u0 -e1-> u1 -e2-> ... -> uA`` over ``props``."""
    states = [f"u{k}" for k in range(len(events))] + ["uA"]
    lines = [f"propositions: {' '.join(props)}", f"states: {' '.join(states)}",
             "initial: u0", "final: uA"]
    lines += [f"{a} -> {b} : {e}"
              for a, b, e in zip(states[:-1], states[1:], events, strict=True)]
    return from_text("\n".join(lines) + "\n")


SHARED_CHAINS = [["by", "br", "g"], ["by", "bg", "br"], ["bg", "br"]]


@pytest.mark.parametrize("agent", [0, 1, 2], ids=["A1", "A2", "A3"])
def test_env_traces_give_the_papers_rms_with_the_hypothesis_and_two_states_without(
        three_buttons, agent):
    """Random exploration in the isolated env (physical labels): the observed traces alone
    give the 2-state RM; with the hypothesis over every event, the paper's RM (A1 exactly;
    A2 as the paper learnt it, without its back edge; A3 likewise); over the shared events
    (training's default), the chain of the shared events."""
    train = collect_isolated(three_buttons, agent, 256, seed=0, labelling="physical")
    props = local_propositions("three-buttons", 3, agent)
    plain = learn_rm(train, propositions=props, timeout=60)
    assert plain.rm.n_states == 2
    res = learn_rm(with_necessary_events(train), propositions=props, timeout=60)
    truth = TB_LOCAL[agent]
    target = truth if agent == 0 else without_back_edges(truth)
    assert equivalent(res.rm, target, labels="events")[0], str(res.rm)
    assert misfits(res.rm, train) == ([], [])
    shared = shared_propositions("three-buttons", 3, agent)
    res = learn_rm(with_necessary_events(train, among=shared), propositions=props, timeout=60)
    assert equivalent(res.rm, chain(props, SHARED_CHAINS[agent]), labels="events")[0], \
        str(res.rm)
