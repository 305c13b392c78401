"""The CNF of the hand-over's CaDiCaL (deeprm.induction.cnf): stays for unread transitions,
suffix pairs and shared subtrees, each exactly as a brute force finds it, keeping every
answer of the CNF without it."""

from __future__ import annotations

import itertools

import pytest
from pysat.solvers import Solver

from deeprm.induction import cnf, handover, sat
from deeprm.induction.cnf import encode, pairs_of, subtree_classes
from deeprm.induction.decode import event_rm
from deeprm.induction.inducer import Inducer, learn_rm
from deeprm.induction.synthetic import random_rm, rm_walk_traces
from deeprm.induction.traces import misfits
from deeprm.rm import equivalent

# -- unread stay
SIZE = 5
TRUTH = random_rm(SIZE, 6, 2)
TRACES = rm_walk_traces(TRUTH, 300, seed=2)


def problem() -> dict:
    inducer = Inducer(TRUTH.propositions)
    inducer.add(TRACES)
    return sat.event_problem(inducer.tree, TRUTH.propositions)


@pytest.mark.parametrize("options", [{}, {"symmetry": "none"}, {"symmetry": "first-use"},
                                     {"node_states": "exactly-one"},
                                     {"shared_subtrees": False}])
def test_the_clauses_keep_every_answer(options):
    base = {**problem(), **options}
    for n in range(SIZE - 2, SIZE + 1):
        with_ = sat.decide({**base, "n": n})  # the default
        without = sat.decide({**base, "n": n, "unread_stay": False})
        assert with_["sat"] == without["sat"] == (n == SIZE), f"{n} states, {options}"
        assert with_["clauses"] == without["clauses"] + (n - 1) * base["events"]
    rm = event_rm(with_["transitions"], SIZE, TRUTH.propositions)
    assert misfits(rm, TRACES) == ([], [])


def models(clauses: list[list[int]], block: list[int], limit: int):
    """Up to ``limit`` models, each differing from the ones before on ``block``'s vars."""
    with Solver(name="cadical195", bootstrap_with=clauses) as solver:
        for _ in range(limit):
            if not solver.solve():
                return
            true = {lit for lit in solver.get_model() if lit > 0}
            yield true
            solver.add_clause([-v if v in true else v for v in block])


def test_a_transition_that_moves_has_a_reader_in_every_model():
    p = problem()
    parent, via, accept, k = p["parent"], p["via"], set(p["accept"]), p["events"]
    cls = subtree_classes(parent, via, accept)
    readers: dict[int, set[int]] = {}
    for c in range(1, len(parent)):
        readers.setdefault(via[c], set()).add(cls[parent[c]])
    k += 1  # one more event, which no trace has: it must never move a state
    n = SIZE + 1  # a state more than needed: room for don't-cares
    for stay, expect_free in ((True, False), (False, True)):
        clauses, pool = encode(parent, via, accept, k, n, unread_stay=stay)
        d = [pool.id(("d", u, a, w)) for u in range(n - 1) for a in range(k)
             for w in range(n)]
        free = False
        for true in models(clauses, d, 30):
            for u in range(n - 1):
                for a in range(k):
                    for w in range(n):
                        if w != u and pool.id(("d", u, a, w)) in true:
                            read = any(pool.id(("x", q, u)) in true
                                       for q in readers.get(a, ()))
                            free |= not read
                            if stay:
                                assert read, f"u{u} moves on event {a} that none reads there"
        with Solver(name="cadical195", bootstrap_with=clauses) as solver:
            solver.add_clause([pool.id(("d", u, k - 1, w)) for u in range(n - 1)
                               for w in range(n) if w != u])
            moves = solver.solve()
        assert moves is expect_free  # the unread event moves a state only without them


def test_learn_rm_learns_the_same_counts_with_and_without():
    kw = dict(propositions=TRUTH.propositions, slice_conflicts=1)  # every count handed over
    with_, without = learn_rm(TRACES, **kw), learn_rm(TRACES, unread_stay=False, **kw)
    assert [c.sat for c in with_.calls] == [c.sat for c in without.calls]
    assert with_.rm.n_states == without.rm.n_states == SIZE
    assert misfits(with_.rm, TRACES) == ([], [])


# -- suffix pairs
def tree_of(size: int, props: int, seed: int, walks: int):
    truth = random_rm(size, props, seed)
    traces = rm_walk_traces(truth, walks, seed=seed)
    inducer = Inducer(truth.propositions)
    inducer.add(traces)
    return truth, traces, inducer


def brute_force(parent: list[int], via: list[int], accept: set[int]) -> set[tuple[int, int]]:
    """Every pair with a common event sequence of two or more events that ends at a goal
    node from one and at another node from the other."""
    children: dict[int, dict[int, int]] = {v: {} for v in range(len(parent))}
    for c in range(1, len(parent)):
        children[parent[c]][via[c]] = c

    def ends(v: int) -> dict[tuple[int, ...], bool]:  # suffix -> ends at a goal node
        out, stack = {}, [(v, ())]
        while stack:
            node, seq = stack.pop()
            if len(seq) >= 2:
                out[seq] = node in accept
            stack += [(c, seq + (a,)) for a, c in children[node].items()]
        return out

    table = {v: ends(v) for v in range(len(parent))}
    return {(v, w) for v, w in itertools.combinations(range(len(parent)), 2)
            if any(s in table[w] and table[w][s] != goal for s, goal in table[v].items())}


def test_the_pairs_are_those_of_a_brute_force():
    _, _, inducer = tree_of(4, 6, 1, 40)
    problem = sat.event_problem(inducer.tree, inducer.propositions)
    parent, via, accept = problem["parent"], problem["via"], set(problem["accept"])
    expected = brute_force(parent, via, accept)
    assert len(expected) > 10  # the case has pairs to find
    assert pairs_of(parent, via, accept) == expected


def test_a_limit_keeps_a_subset_within_it_and_the_cnf_its_answers(monkeypatch):
    """A capped walk gives some of the pairs, never more than the limit; the CNF takes
    ``PAIRS_PER_NODE`` a node at most and still answers as the truth says."""
    size = 5
    _, _, inducer = tree_of(size, 6, 2, 300)
    problem = {**sat.event_problem(inducer.tree, inducer.propositions),
               "shared_subtrees": False}  # each node's own pairs, to count the clauses
    parent, via, accept = problem["parent"], problem["via"], set(problem["accept"])
    full, nodes = pairs_of(parent, via, accept), len(parent)
    per_node = len(full) / 3 / nodes  # the CNF's own cap, set to bind here
    capped = pairs_of(parent, via, accept, limit=per_node * nodes)
    assert 0 < len(capped) <= len(full) / 3 and capped < full
    assert pairs_of(parent, via, accept, limit=10**9) == full
    monkeypatch.setattr(cnf, "PAIRS_PER_NODE", per_node)
    without = sat.decide({**problem, "n": size, "suffix_pairs": False})
    for n in (size - 1, size):
        answer = sat.decide({**problem, "n": n})
        assert answer["sat"] == (n == size)
    assert answer["clauses"] == without["clauses"] + len(capped) * (size - 1)


def test_the_true_rms_run_never_puts_a_pair_in_one_state():
    truth, _, inducer = tree_of(6, 7, 0, 300)
    tree = inducer.tree
    problem = sat.event_problem(tree, inducer.propositions)
    pairs = pairs_of(problem["parent"], problem["via"], set(problem["accept"]))
    state = [truth.u0] * tree.n_nodes
    for v in range(1, tree.n_nodes):
        state[v] = truth.step(state[tree.parent[v]], tree.labels[tree.via[v]])[0]
    assert len(pairs) > 1000
    assert all(state[v] != state[w] for v, w in pairs)
    # and the pairs are not trivial: some share their parent's state on one side
    assert any(state[v] == state[tree.parent[w]] for v, w in pairs)


@pytest.mark.parametrize("symmetry", ["bfs", "first-use", "none"])
def test_the_pairs_leave_the_answers_as_they_were(symmetry):
    size = 5
    _, traces, inducer = tree_of(size, 6, 2, 300)
    problem = {**sat.event_problem(inducer.tree, inducer.propositions), "symmetry": symmetry,
               "shared_subtrees": False}  # each node's own pairs, to count the clauses
    pairs = pairs_of(problem["parent"], problem["via"], set(problem["accept"]))
    for n in range(size - 2, size + 1):
        with_pairs = sat.decide({**problem, "n": n, "suffix_pairs": True})
        without = sat.decide({**problem, "n": n, "suffix_pairs": False})
        assert sat.decide({**problem, "n": n})["clauses"] == with_pairs["clauses"]  # default
        assert with_pairs["sat"] == without["sat"] == (n == size), f"{n} states"
        assert with_pairs["clauses"] == without["clauses"] + len(pairs) * (n - 1)
    rm = event_rm(with_pairs["transitions"], size, inducer.propositions)
    assert misfits(rm, traces) == ([], [])


def test_learnrm_with_the_pairs_learns_the_same_rm(monkeypatch):
    """Every count handed over to CaDiCaL (slice_conflicts=1), with and without the pairs:
    the same minimal RM, and the pairs reach the CNF's question unless switched off."""
    truth = random_rm(6, 7, 0)
    traces = rm_walk_traces(truth, 500, seed=0)
    asked = []
    real_start = handover.sat_start
    monkeypatch.setattr(handover, "sat_start",
                        lambda problem: asked.append(problem["suffix_pairs"]) or
                        real_start(problem))
    kw = dict(propositions=truth.propositions, slice_conflicts=1)
    plain = learn_rm(traces, suffix_pairs=False, **kw)
    assert set(asked) == {False}
    paired = learn_rm(traces, **kw)  # the default
    assert set(asked) == {False, True}
    assert plain.status == paired.status == "ok"
    assert [c.sat for c in paired.calls] == [c.sat for c in plain.calls] == [False] * 4 + [True]
    assert equivalent(paired.rm, truth, labels="events")[0]
    assert paired.rm.n_states == plain.rm.n_states == 6


# -- shared subtrees
def problem_of(size: int, props: int, seed: int, walks: int):
    truth = random_rm(size, props, seed)
    traces = rm_walk_traces(truth, walks, seed=seed)
    inducer = Inducer(truth.propositions)
    inducer.add(traces)
    return truth, traces, sat.event_problem(inducer.tree, truth.propositions)


def subtree(parent: list[int], via: list[int], accept: set[int], v: int) -> frozenset:
    """Node ``v``'s subtree as the event sequences below it, each with its end's kind."""
    children: dict[int, list[int]] = {u: [] for u in range(len(parent))}
    for c in range(1, len(parent)):
        children[parent[c]].append(c)
    out, stack = set(), [(v, ())]
    while stack:
        node, seq = stack.pop()
        out.add((seq, node in accept))
        stack += [(c, seq + (via[c],)) for c in children[node]]
    return frozenset(out)


@pytest.mark.parametrize("size,props,seed", [(4, 6, 1), (6, 7, 0)])
def test_the_classes_are_the_nodes_with_equal_subtrees(size, props, seed):
    _, _, problem = problem_of(size, props, seed, 200)
    parent, via, accept = problem["parent"], problem["via"], set(problem["accept"])
    classes = subtree_classes(parent, via, accept)
    trees = [subtree(parent, via, accept, v) for v in range(len(parent))]
    by_tree: dict[frozenset, set[int]] = {}
    for v, t in enumerate(trees):
        by_tree.setdefault(t, set()).add(classes[v])
    assert all(len(c) == 1 for c in by_tree.values())  # equal subtrees, one class
    assert len(by_tree) == len(set(classes)) < len(parent)  # one subtree a class; some shared
    first = {}
    for v, c in enumerate(classes):
        first.setdefault(c, v)
    assert sorted(first.values()) == [first[c] for c in range(len(first))]  # numbered in order


def test_a_child_numbered_before_its_parent_is_one_clear_error():
    with pytest.raises(ValueError, match="tree node 1's parent 2 is not numbered before it"):
        subtree_classes([-1, 2, 0], [-1, 0, 1], set())


@pytest.mark.parametrize("symmetry", ["bfs", "none"])
def test_the_shared_cnf_keeps_every_answer(symmetry):
    size = 5
    _, traces, problem = problem_of(size, 6, 2, 300)
    problem = {**problem, "symmetry": symmetry}
    for n in range(size - 2, size + 1):
        shared = sat.decide({**problem, "n": n})  # the default
        own = sat.decide({**problem, "n": n, "shared_subtrees": False})
        assert shared["sat"] == own["sat"] == (n == size), f"{n} states"
        assert shared["vars"] < own["vars"] and shared["clauses"] < own["clauses"]
    rm = event_rm(shared["transitions"], size, problem_of(size, 6, 2, 300)[0].propositions)
    assert misfits(rm, traces) == ([], [])


@pytest.mark.parametrize("options", [{"symmetry": "first-use"},
                                     {"node_states": "exactly-one"}])
def test_no_sharing_where_a_node_needs_its_own_state(options):
    """The first-use order and the exactly-one CNF speak of each node's own state: there
    the CNF stays each node's own."""
    _, _, problem = problem_of(5, 6, 2, 300)
    problem = {**problem, "n": 5, **options}
    assert sat.decide(problem)["vars"] == sat.decide({**problem, "shared_subtrees": False})["vars"]


def test_learnrm_with_shared_subtrees_learns_a_minimal_rm_that_fits():
    truth = random_rm(6, 7, 0)
    traces = rm_walk_traces(truth, 500, seed=0)
    kw = dict(propositions=truth.propositions, slice_conflicts=1)
    shared = learn_rm(traces, **kw)  # the default
    own = learn_rm(traces, shared_subtrees=False, **kw)
    assert [c.sat for c in shared.calls] == [c.sat for c in own.calls] == [False] * 4 + [True]
    assert shared.rm.n_states == own.rm.n_states == truth.n_states
    assert misfits(shared.rm, traces) == ([], [])
