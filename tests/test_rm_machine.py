"""RewardMachine and Edge: validation and the semantics of delta_u, delta_r and traversals."""

from __future__ import annotations

import pytest

from deeprm.rm import Edge, RewardMachine, RMError
from deeprm.rm.library import three_buttons_global, three_buttons_local

PROPS = ("a", "b", "c")


def rm_with(*edges: Edge, states: tuple[str, ...] = ("u0", "u1", "uA")) -> RewardMachine:
    return RewardMachine(PROPS, states, "u0", "uA", edges)


def test_edge_formula_is_canonical() -> None:
    edge = Edge("u3", "u2", ("!br", "a2lr", "!br"))
    assert edge.formula == ("a2lr", "!br")
    assert edge.positives == {"a2lr"} and edge.negatives == {"br"}
    assert Edge("u3", "u2", "a2lr & !br") == edge
    assert str(edge) == "u3 -> u2 : a2lr & !br"
    assert Edge("u0", "u1", ("!r10", "!r2", "r1")).formula == ("r1", "!r2", "!r10")


@pytest.mark.parametrize(
    ("formula", "message"),
    [
        ((), "empty formula"),
        ("  ", "empty formula"),
        (("a", "!a"), "contradictory formula (a and !a)"),
        (("!a", "!b"), "formula '!a & !b' has no positive literal"),
        (("a b",), "invalid literal 'a b'"),
        ("a & & b", "invalid literal ''"),
    ],
)
def test_bad_formulas(formula: tuple[str, ...] | str, message: str) -> None:
    with pytest.raises(RMError) as err:
        Edge("u0", "u1", formula)
    assert str(err.value).startswith(message)


@pytest.mark.parametrize(
    ("edges", "message"),
    [
        ((Edge("u0", "u9", "a"),), "unknown state 'u9' (states: u0 u1 uA)"),
        ((Edge("u0", "u1", "bb"),), "unknown proposition 'bb' (did you mean 'b'?)"),
        ((Edge("uA", "u1", "a"),), "edge 'uA -> u1 : a' leaves the final state uA"),
        ((Edge("u1", "u1", "a"),), "self-loop edge 'u1 -> u1 : a'"),
        (
            (Edge("u0", "u1", "a"), Edge("u0", "uA", "b & !c")),
            "non-deterministic: edges 'u0 -> u1 : a' and 'u0 -> uA : b & !c' leave u0",
        ),
        ((Edge("u0", "u1", "a"), Edge("u0", "u1", "a")), "non-deterministic"),
    ],
)
def test_invalid_machines(edges: tuple[Edge, ...], message: str) -> None:
    with pytest.raises(RMError) as err:
        rm_with(*edges)
    assert message in str(err.value)
    assert err.value.edges  # parsers use this to find the line
    assert isinstance(err.value, ValueError)


def test_invalid_states_and_propositions() -> None:
    with pytest.raises(RMError, match="duplicate state 'u1'"):
        rm_with(states=("u0", "u1", "u1", "uA"))
    with pytest.raises(RMError, match="duplicate proposition 'a'"):
        RewardMachine(("a", "a"), ("u0", "uA"), "u0", "uA", ())
    with pytest.raises(RMError, match="initial state: unknown state 'v0'"):
        RewardMachine(PROPS, ("u0", "uA"), "v0", "uA", ())
    with pytest.raises(RMError, match="must differ"):
        RewardMachine(PROPS, ("u0", "uA"), "u0", "u0", ())
    with pytest.raises(RMError, match="invalid state name 'u 1'"):
        rm_with(states=("u0", "u 1", "uA"))


def test_errors_are_not_cached() -> None:
    # formulas and name tuples are checked once and cached; a bad one must fail every time
    for _ in range(2):
        with pytest.raises(RMError, match="contradictory formula"):
            Edge("u0", "u1", ("a", "!a"))
        with pytest.raises(RMError, match="duplicate proposition 'a'"):
            RewardMachine(("a", "a"), ("u0", "uA"), "u0", "uA", ())
    with pytest.raises(RMError, match="invalid literal"):  # unhashable: the uncached check
        Edge("u0", "u1", (["a"],))  # type: ignore[arg-type]


@pytest.mark.parametrize("formula", [None, "a", "b & a", "c & !a & b"])
def test_single_edge_equals_the_checked_constructor(formula: str | None) -> None:
    edge = None if formula is None else Edge("u0", "uA", formula)
    fast = RewardMachine.single_edge(PROPS, edge)
    checked = RewardMachine(PROPS, ("u0", "uA"), "u0", "uA", () if edge is None else (edge,))
    assert fast == checked and hash(fast) == hash(checked)
    assert fast._index == checked._index and fast._out == checked._out
    for label in ({"a"}, {"a", "b"}, {"a", "b", "c"}, set()):
        assert fast.step("u0", label) == checked.step("u0", label)


def test_single_edge_checks_its_input() -> None:
    with pytest.raises(RMError, match="not an edge u0 -> uA"):
        RewardMachine.single_edge(PROPS, Edge("u0", "u1", "a"))
    with pytest.raises(RMError, match="not an edge u0 -> uA"):
        RewardMachine.single_edge(PROPS, Edge("u0", "uA", "zz"))
    with pytest.raises(RMError, match="invalid proposition name"):
        RewardMachine.single_edge(("a b",), None)


def test_contradicting_edges_are_deterministic() -> None:
    rm = rm_with(Edge("u0", "u1", "a & !b"), Edge("u0", "uA", "b & !a"))
    assert rm.delta_u("u0", {"a"}) == "u1"
    assert rm.delta_u("u0", {"b", "c"}) == "uA"
    assert rm.delta_u("u0", {"a", "b"}) == "u0"  # satisfies neither: stays


def test_edges_are_stored_canonically() -> None:
    e1, e2 = Edge("u0", "u1", "a"), Edge("u1", "uA", "b")
    assert rm_with(e2, e1) == rm_with(e1, e2)
    assert rm_with(e2, e1).edges == (e1, e2)
    assert hash(rm_with(e2, e1)) == hash(rm_with(e1, e2))
    one = RewardMachine(list(PROPS), ["u0", "uA"], "u0", "uA", [Edge("u0", "uA", "a")])
    assert isinstance(one.edges, tuple) and isinstance(one.states, tuple)
    assert one == RewardMachine(PROPS, ("u0", "uA"), "u0", "uA", (Edge("u0", "uA", "a"),))


def test_delta_u_and_delta_r() -> None:
    rm = three_buttons_local(1)
    assert rm.delta_u("u0", frozenset()) == "u0"  # the empty label never moves an RM
    assert rm.delta_u("u0", {"by"}) == "u1"
    assert rm.delta_u("u0", {"bg"}) == "u0"  # no edge: stay
    assert rm.delta_u("u3", {"a2lr"}) == "u2"
    assert rm.delta_u("u3", {"a2lr", "br"}) == "u3"
    assert rm.delta_u("u3", {"br", "zz"}) == "uA"  # unknown propositions are ignored
    assert rm.delta_u("uA", {"by"}) == "uA"
    assert rm.delta_r("u3", "uA") == 1.0
    assert rm.delta_r("uA", "uA") == 0.0
    assert rm.delta_r("u2", "u3") == 0.0
    assert rm.step("u3", {"br"}) == ("uA", 1.0)
    with pytest.raises(RMError, match="unknown state 'u7'"):
        rm.delta_u("u7", {"by"})


def test_a3_goal_trace_and_its_prefixes() -> None:
    rm = three_buttons_local(2)
    trace = [set(), {"bg"}, {"a3br"}, {"a3lr"}, {"a3br"}, {"br"}]
    assert rm.traverse(trace) == ["u0", "u0", "u1", "u2", "u1", "u2", "uA"]
    assert rm.accepts(trace)
    for n in range(len(trace)):
        assert not rm.accepts(trace[:n]), n


def test_sequential_mode_applies_events_one_at_a_time() -> None:
    rm = three_buttons_global()
    both = {"a2br", "a3br"}
    assert rm.step("u2", both) == ("u2", 0.0)
    assert rm.step("u2", both, sequential=True) == ("u5", 0.0)
    assert rm.traverse([{"by"}, {"bg"}, both], sequential=True)[-1] == "u5"
    assert rm.traverse([{"by"}, {"bg"}, both])[-1] == "u2"
    # reward is collected when uA is entered part-way through a label
    assert rm.step("u6", ["g", "by"], sequential=True) == ("uA", 1.0)


def test_sequential_order() -> None:
    rm = three_buttons_local(2)  # u2 -> u1 : a3lr & !br, u2 -> uA : br & !a3lr
    assert rm.step("u2", ["br", "a3lr"], sequential=True) == ("uA", 1.0)
    assert rm.step("u2", ["a3lr", "br"], sequential=True) == ("u1", 0.0)
    # a set is applied in the RM's proposition order (bg a3br a3lr br)
    assert rm.step("u2", {"br", "a3lr"}, sequential=True) == ("u1", 0.0)


def test_scripted_team_trace_reaches_ua_at_step_17() -> None:
    events = {2: "by", 6: "bg", 10: "a2br", 11: "a3br", 12: "br", 17: "g"}
    trace = [{events[t]} if t in events else set() for t in range(1, 18)]
    for sequential in (False, True):
        states = three_buttons_global().traverse(trace, sequential)
        assert states[17] == "uA" and states[16] == "u6"
        assert states.index("uA") == 17
        assert [states[t] for t in (2, 6, 10, 11, 12)] == ["u1", "u2", "u3", "u5", "u6"]


def test_trivial_rm_accepts_nothing() -> None:
    rm = RewardMachine.trivial(PROPS)
    assert rm.states == ("u0", "uA") and rm.edges == () and rm.propositions == PROPS
    assert not rm.accepts([{"a"}, {"a", "b", "c"}])


def test_structure_helpers() -> None:
    rm = three_buttons_global()
    assert rm.n_states == 8 and rm.index("u0") == 0 and rm.index("uA") == 7
    assert [str(e) for e in rm.outgoing("u2")] == [
        "u2 -> u3 : a2br & !a3br",
        "u2 -> u4 : a3br & !a2br",
    ]
    wider = rm.with_propositions((*rm.propositions, "extra"))
    assert wider.propositions[-1] == "extra" and wider.edges == rm.edges
    assert wider != rm
    with pytest.raises(RMError, match="missing by"):
        rm.with_propositions(("bg",))
    assert repr(rm).startswith("RewardMachine(states=8, edges=12")
