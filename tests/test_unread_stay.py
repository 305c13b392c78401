"""Every transition that no example reads is a stay in the CNF (deeprm.induction.cnf.
unread_stays): where no tree node in u reads event a, a leaves u where it is. The clauses
must keep every answer of the CNF without them, under every symmetry breaking, give
models that fit, and hold in every model: a transition that moves has a reader."""

from __future__ import annotations

import pytest
from pysat.solvers import Solver

from deeprm.induction import sat
from deeprm.induction.cnf import encode, subtree_classes
from deeprm.induction.collect import random_rm, rm_walk_traces
from deeprm.induction.decode import event_rm
from deeprm.induction.inducer import Inducer, learn_rm
from deeprm.induction.traces import misfits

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
