"""CaDiCaL's edge search after the hand-over (deeprm.induction.search.fewest_edges): among the
RMs with the state count found, fewer edges, proven the fewest on all examples where its
conflict budget allows; a deadline during the search keeps the model found so far."""

from __future__ import annotations

import sys
import time

import pytest
from pysat.card import CardEnc, EncType
from pysat.solvers import Solver

import deeprm.induction.solver as solver_module
from deeprm.induction import sat
from deeprm.induction.cnf import encode
from deeprm.induction.decode import event_rm
from deeprm.induction.handover import question
from deeprm.induction.inducer import Inducer, learn_rm
from deeprm.induction.synthetic import random_rm, rm_walk_traces
from deeprm.induction.traces import misfits

TRUTH = random_rm(7, 8, seed=0)
TRACES = rm_walk_traces(TRUTH, 300, seed=0)  # CaDiCaL's first 7-state model: 14 edges


@pytest.fixture(scope="module")
def problem() -> dict:
    inducer = Inducer(TRUTH.propositions)
    inducer.add(TRACES)
    return {**sat.event_problem(inducer.tree, inducer.propositions), "n": 7}


def fits_with_at_most(problem: dict, edges: int) -> bool:
    """An independent check: is there a 7-state model with at most ``edges`` edges?"""
    n, k = problem["n"], problem["events"]
    clauses, pool = encode(problem["parent"], problem["via"], set(problem["accept"]), k, n)
    moves = [-pool.id(("d", u, a, u)) for u in range(n - 1) for a in range(k)]
    bound = CardEnc.atmost(lits=moves, bound=edges, top_id=pool.top, encoding=EncType.seqcounter)
    with Solver(name="cadical195", bootstrap_with=clauses + bound.clauses) as s:
        return bool(s.solve())


def test_the_edge_search_reaches_a_proven_fewest(problem):
    first = sat.decide(problem)
    best = sat.decide({**problem, "optimise_conflicts": 100_000})
    assert first["optimal"] is None and best["optimal"] is True
    assert best["edges"] < first["edges"]  # a real reduction is tested
    assert best["edges"] == len(best["transitions"])
    assert fits_with_at_most(problem, best["edges"])
    assert not fits_with_at_most(problem, best["edges"] - 1)
    rm = event_rm(best["transitions"], 7, TRUTH.propositions)
    assert misfits(rm, TRACES) == ([], [])
    again = sat.decide({**problem, "optimise_conflicts": 100_000})
    assert again["transitions"] == best["transitions"]  # deterministic


def test_out_of_conflicts_the_edge_search_is_not_proven(problem):
    short = sat.decide({**problem, "optimise_conflicts": 1})
    assert short["sat"] and short["optimal"] is False
    assert short["edges"] <= sat.decide(problem)["edges"]


def test_a_deadline_during_the_edge_search_keeps_the_provisional_model():
    line = '{"sat": true, "transitions": [[0, 0, 1]], "edges": 1, "optimal": false}'
    child = [sys.executable, "-c",
             f"import time; print({line!r}, flush=True); time.sleep(60)"]
    pending = sat.Pending({}, command=child)
    try:
        t0 = time.perf_counter()
        answer = pending.result(deadline=t0 + 3.0)
        assert answer == {"sat": True, "transitions": [[0, 0, 1]], "edges": 1,
                          "optimal": False}
        assert time.perf_counter() - t0 < 10
    finally:
        pending.close()
    silent = sat.Pending({}, command=[sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        assert silent.result(deadline=time.perf_counter() + 0.5) is None  # no model yet
    finally:
        silent.close()


def test_learnrm_keeps_cadicals_fewest_edges_without_clingos_optimisation(monkeypatch):
    optimised, real = [], solver_module.Solver.solve
    monkeypatch.setattr(solver_module.Solver, "solve", lambda self, *a, **kw: optimised.append(
        a[1]) or real(self, *a, **kw))
    res = learn_rm(TRACES, propositions=TRUTH.propositions, slice_conflicts=1)
    assert res.status == "ok" and res.rm.n_states == 7
    assert res.calls[-1].optimal  # the edges are proven the fewest
    assert not any(optimised)  # clingo never optimised: every count was handed over
    inducer = Inducer(TRUTH.propositions)
    inducer.add(TRACES)
    fewest = sat.decide({**sat.event_problem(inducer.tree, inducer.propositions), "n": 7,
                         "optimise_conflicts": 100_000})["edges"]
    assert len(res.rm.edges) == fewest
    assert misfits(res.rm, TRACES) == ([], [])
    plain = Inducer(TRUTH.propositions, optimise=False)
    plain.add(TRACES)
    assert question(plain, 7)["optimise_conflicts"] == 0  # no edge search then
