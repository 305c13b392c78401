"""RM operations: equivalence, projection, parallel composition, and the event-RM builder."""

from __future__ import annotations

import itertools
import random

import pytest

from deeprm import tasks
from deeprm.rm import (
    Edge,
    RewardMachine,
    RMError,
    compose,
    equivalent,
    from_event_transitions,
    project,
)
from deeprm.rm.events import build_event_rm
from deeprm.rm.library import task_rms, three_buttons_global, three_buttons_local


def local_sets(task: str, n: int) -> list[tuple[str, ...]]:
    return [tasks.local_propositions(task, n, i) for i in range(n)]


def event_traces(props: tuple[str, ...], max_len: int):
    for n in range(max_len + 1):
        yield from ([{p} for p in t] for t in itertools.product(props, repeat=n))


# -- equivalence -------------------------------------------------------------------------------
def test_equivalent_to_itself_and_renamed() -> None:
    rm = three_buttons_global()
    assert equivalent(rm, rm) == (True, None)
    renamed = from_event_transitions(
        rm.propositions,
        ["s" + u for u in rm.states],
        "su0",
        "suA",
        [("s" + e.src, next(iter(e.positives)), "s" + e.dst) for e in rm.edges],
    )
    assert equivalent(rm, renamed) == (True, None)


@pytest.mark.parametrize("labels", ["all", "events"])
def test_shortest_distinguishing_trace_of_a_mutant(labels: str) -> None:
    a3 = three_buttons_local(2)
    mutant = from_event_transitions(  # u2 -a3lr-> u0 instead of u1
        a3.propositions,
        a3.states,
        "u0",
        "uA",
        [("u0", "bg", "u1"), ("u1", "a3br", "u2"), ("u2", "a3lr", "u0"), ("u2", "br", "uA")],
    )
    same, trace = equivalent(a3, mutant, labels=labels)
    assert not same and trace is not None
    assert a3.accepts(trace) != mutant.accepts(trace)
    assert len(trace) == 5
    # and it is shortest: no event trace of length <= 4 tells them apart
    for short in event_traces(a3.propositions, 4):
        assert a3.accepts(short) == mutant.accepts(short)


def test_all_labels_see_what_events_do_not() -> None:
    a = RewardMachine(("p", "q"), ("u0", "uA"), "u0", "uA", (Edge("u0", "uA", "p"),))
    b = RewardMachine(("p", "q"), ("u0", "uA"), "u0", "uA", (Edge("u0", "uA", "p & !q"),))
    assert equivalent(a, b, labels="events") == (True, None)
    assert equivalent(a, b, labels="all") == (False, [frozenset({"p", "q"})])
    assert equivalent(a, b, propositions=("p",)) == (True, None)  # q is then always false


def test_equivalence_over_different_proposition_sets() -> None:
    a = RewardMachine(("p",), ("u0", "uA"), "u0", "uA", (Edge("u0", "uA", "p"),))
    b = RewardMachine(
        ("p", "q"),
        ("u0", "u1", "uA"),
        "u0",
        "uA",
        (Edge("u0", "uA", "p & !q"), Edge("u0", "u1", "q & !p"), Edge("u1", "uA", "p")),
    )
    # {p, q} moves a (which ignores q) to uA but leaves b in u0
    assert equivalent(a, b) == (False, [frozenset({"p", "q"})])
    # with single events both accept exactly the traces in which p occurs
    assert equivalent(a, b, labels="events") == (True, None)


def test_equivalence_errors() -> None:
    props = tuple(f"p{i}" for i in range(21))
    wide = Edge("u0", "uA", ("p0", *("!" + p for p in props[1:])))
    rm = RewardMachine(props, ("u0", "uA"), "u0", "uA", (wide,))
    with pytest.raises(RMError, match="21 propositions matter at"):
        equivalent(rm, rm)
    assert equivalent(rm, rm, labels="events") == (True, None)
    with pytest.raises(RMError, match="labels must be"):
        equivalent(rm, rm, labels="some")  # type: ignore[arg-type]


# -- projection --------------------------------------------------------------------------------
@pytest.mark.parametrize("agent", range(3))
def test_projection_of_three_buttons_gives_the_paper_local_rms(agent: int) -> None:
    local = project(three_buttons_global(), tasks.THREE_BUTTONS_LOCAL[agent])
    assert equivalent(local, three_buttons_local(agent), labels="events") == (True, None)
    assert local == three_buttons_local(agent)  # same names, edges and propositions too


@pytest.mark.parametrize("n", [2, 3, 4])
def test_projection_of_rendezvous(n: int) -> None:
    global_rm, local_rms = task_rms("rendezvous", n)
    for i, props in enumerate(local_sets("rendezvous", n)):
        local = project(global_rm, props)
        assert equivalent(local, local_rms[i], labels="events") == (True, None)
        assert local.n_states == 4


def test_projection_determinises_and_merges() -> None:
    # a and b are invisible: u0, u1, u2 merge, and on c the merged class may go to u3 or u4.
    rm = from_event_transitions(
        ("a", "b", "c", "d", "e"),
        ("u0", "u1", "u2", "u3", "u4", "uA"),
        "u0",
        "uA",
        [("u0", "a", "u1"), ("u0", "b", "u2"), ("u1", "c", "u3"), ("u2", "c", "u4"),
         ("u3", "d", "uA"), ("u4", "e", "uA")],
    )  # fmt: skip
    expected = from_event_transitions(
        ("c", "d", "e"), ("u0", "u1", "uA"), "u0", "uA",
        [("u0", "c", "u1"), ("u1", "d", "uA"), ("u1", "e", "uA")],
    )  # fmt: skip
    assert project(rm, ("c", "d", "e")) == expected


def test_projection_errors() -> None:
    rm = three_buttons_global()
    with pytest.raises(RMError, match="unknown proposition 'bt'"):
        project(rm, ("by", "bt"))
    both = RewardMachine(("a", "b"), ("u0", "uA"), "u0", "uA", (Edge("u0", "uA", "a & b"),))
    with pytest.raises(RMError, match="needs an event RM"):
        project(both, ("a",))


# -- composition -------------------------------------------------------------------------------
def test_composition_of_three_buttons_is_the_global_rm() -> None:
    global_rm, local_rms = task_rms("three-buttons", 3)
    composed = compose(local_rms, tasks.THREE_BUTTONS_LOCAL, propositions=global_rm.propositions)
    assert equivalent(composed, global_rm, labels="events") == (True, None)
    assert composed == global_rm


@pytest.mark.parametrize("n", [2, 3])
def test_composition_of_rendezvous(n: int) -> None:
    global_rm, local_rms = task_rms("rendezvous", n)
    composed = compose(local_rms, local_sets("rendezvous", n))
    assert equivalent(composed, global_rm, labels="events") == (True, None)
    assert composed.n_states == global_rm.n_states


def random_walk(rm: RewardMachine, rng: random.Random, length: int) -> list[list[str]]:
    """Mostly events enabled in ``rm``, sometimes a random event, an empty or a 2-event label."""
    u, trace = rm.u0, []
    for _ in range(length):
        enabled = [next(iter(e.positives)) for e in rm.outgoing(u)]
        roll = rng.random()
        if enabled and roll < 0.75:
            label = [rng.choice(enabled)]
        elif roll < 0.85:
            label = []
        elif roll < 0.93:
            label = [rng.choice(rm.propositions)]
        else:
            label = rng.sample(rm.propositions, 2)
        trace.append(label)
        u = rm.step(u, label, sequential=True)[0]
    return trace


@pytest.mark.parametrize(("task", "n"), [("three-buttons", 3), ("rendezvous", 3)])
def test_composition_agrees_with_the_global_rm_on_random_traces(task: str, n: int) -> None:
    global_rm, local_rms = task_rms(task, n)
    composed = compose(local_rms, local_sets(task, n))
    rng = random.Random(7)
    goals = 0
    for _ in range(300):
        trace = random_walk(global_rm, rng, rng.randint(1, 40))
        g = global_rm.traverse(trace, sequential=True)
        c = composed.traverse(trace, sequential=True)
        assert [v == global_rm.uA for v in g] == [v == composed.uA for v in c], trace
        goals += g[-1] == global_rm.uA
    assert goals >= 30  # the walks include plenty of goal traces


def test_composition_of_ten_agent_rendezvous() -> None:
    # (its speed is a benchmark's business, not a test's: a timed assert fails on a busy CPU)
    global_rm, local_rms = task_rms("rendezvous", 10)
    composed = compose(local_rms, local_sets("rendezvous", 10), global_rm.propositions)
    assert (composed.n_states, len(composed.edges)) == (2048, 15361)
    assert equivalent(composed, global_rm, labels="events") == (True, None)


def test_shared_events_need_every_owner() -> None:
    a = from_event_transitions(("x",), ("u0", "uA"), "u0", "uA", [("u0", "x", "uA")])
    b = from_event_transitions(
        ("x", "y"), ("u0", "u1", "uA"), "u0", "uA", [("u0", "y", "u1"), ("u1", "x", "uA")]
    )
    team = compose([a, b], [("x",), ("x", "y")])
    assert team.traverse([{"x"}, {"y"}, {"x"}]) == ["u0", "u0", "u1", "uA"]


def test_composition_errors() -> None:
    a = three_buttons_local(0)
    with pytest.raises(RMError, match="one proposition set per RM"):
        compose([a], [])
    with pytest.raises(RMError, match="outside its local set: by"):
        compose([a], [("br", "g")])
    with pytest.raises(RMError, match="lacks local propositions g"):
        compose([a], [a.propositions], propositions=("by", "br"))


# -- the event-RM builder ----------------------------------------------------------------------
def test_build_event_rm_minimises_and_names_in_bfs_order() -> None:
    # two copies of "then b": states 1 and 2 are equivalent
    delta = {(0, "a"): 1, (0, "c"): 2, (1, "b"): 3, (2, "b"): 3}

    def step(q: int, e: str) -> int | None:
        return delta.get((q, e))

    plain = build_event_rm(("a", "b", "c"), 0, step, lambda q: q == 3)
    assert plain.states == ("u0", "u1", "u2", "uA")
    small = build_event_rm(("a", "b", "c"), 0, step, lambda q: q == 3, minimise=True)
    assert small.states == ("u0", "u1", "uA")
    assert [str(e) for e in small.edges] == [
        "u0 -> u1 : a & !c",
        "u0 -> u1 : c & !a",
        "u1 -> uA : b",
    ]
    assert equivalent(plain, small) == (True, None)
    with pytest.raises(RMError, match="initial state is accepting"):
        build_event_rm(("a",), 0, step, lambda q: True)
