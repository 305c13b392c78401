"""Tree nodes with equal subtrees share the CNF's variables (deeprm.induction.cnf.
subtree_classes). The classes must be exactly the nodes with equal subtrees (a brute force
over each node's suffixes and their kinds), and the shared CNF must keep every answer of
the CNF with a node's own variables, with fewer variables, and models that fit."""

from __future__ import annotations

import pytest

from deeprm.induction import sat
from deeprm.induction.cnf import subtree_classes
from deeprm.induction.collect import random_rm, rm_walk_traces
from deeprm.induction.decode import event_rm
from deeprm.induction.inducer import Inducer, learn_rm
from deeprm.induction.traces import misfits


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
