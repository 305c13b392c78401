"""The CNF's suffix pairs (deeprm.induction.cnf.pairs_of): tree nodes that no RM puts in one
state. They must be exactly the pairs a brute force over common suffixes finds, never split
the true RM's run, and leave every answer of the CNF as it was."""

from __future__ import annotations

import itertools

import pytest

from deeprm.induction import cnf, handover, sat
from deeprm.induction.cnf import pairs_of
from deeprm.induction.collect import random_rm, rm_walk_traces
from deeprm.induction.decode import event_rm
from deeprm.induction.inducer import Inducer, learn_rm
from deeprm.induction.traces import misfits
from deeprm.rm import equivalent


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
