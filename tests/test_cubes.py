"""CaDiCaL's search in cubes over u0's transitions, and the helper that refutes them from
the other end (deeprm.induction.cubes). The cubes must cover every RM in breadth-first
order exactly once, the forward pass must answer as one search does, the backward pass
must refute exactly the unsatisfiable counts, and LearnRM must learn the same RM with or
without the helper."""

from __future__ import annotations

import sys

import pytest
from pysat.formula import IDPool
from pysat.solvers import Solver

import deeprm.induction.handover as handover_module
from deeprm.induction import sat
from deeprm.induction.cnf import encode
from deeprm.induction.cubes import CubeTree, backward, forward, passes_meet
from deeprm.induction.decode import event_rm
from deeprm.induction.inducer import Inducer, learn_rm
from deeprm.induction.synthetic import random_rm, rm_walk_traces
from deeprm.induction.traces import misfits

TRUTH = random_rm(6, 7, seed=0)
# the largest random problem of the parametrised checks: 3-6 s each, so run with `-m slow`
BIGGEST = pytest.param(6, 7, 0, marks=pytest.mark.slow)
TRACES = rm_walk_traces(TRUTH, 500, seed=0)  # needs all 6 states (README's rand-6-s0)


def problem_of(truth, traces) -> dict:
    inducer = Inducer(truth.propositions)
    inducer.add(traces)
    return sat.event_problem(inducer.tree, truth.propositions)


@pytest.mark.parametrize("n,k,events", [(2, 3, 3), (3, 3, 3), (4, 4, 2), (5, 3, 3), (6, 4, 4)])
def test_the_cubes_are_exactly_the_rows_of_u0_in_breadth_first_order(n, k, events):
    """Every assignment of u0's first targets that the CNF's symmetry breaking allows (a
    one-node tree: no example constrains the RM) is exactly one cube, and every cube
    is one of them."""
    clauses, pool = encode([-1], [-1], set(), k, n, unread_stay=False)  # all events free
    cubes = CubeTree(pool, n, k, events).cubes()
    row = [pool.id(("d", 0, a, w)) for a in range(min(events, k)) for w in range(n)]
    rows = set()
    with Solver(name="cadical195", bootstrap_with=clauses) as solver:
        while solver.solve():
            true = frozenset(v for v in row if solver.get_model()[v - 1] > 0)
            rows.add(true)
            solver.add_clause([-v for v in true])
    assert len(set(map(frozenset, cubes))) == len(cubes)
    assert set(map(frozenset, cubes)) == rows


def _refuted(problem: dict, cubes: range) -> bool:
    """Whether the count has no model in any of these cubes (each solved on its own)."""
    clauses, pool = encode(problem["parent"], problem["via"], set(problem["accept"]),
                           problem["events"], problem["n"])
    every = CubeTree(pool, problem["n"], problem["events"], problem["cube_events"]).cubes()
    with Solver(name="cadical195", bootstrap_with=clauses) as solver:
        return not any(solver.solve(assumptions=every[i]) for i in cubes)


@pytest.mark.parametrize("size,props,seed", [(4, 6, 1), (5, 6, 2), BIGGEST])
def test_cubes_and_their_helper_keep_every_answer(size, props, seed):
    """At every count: the forward pass answers as one search (with 1 and with 4 cube
    events), with a model that fits; the backward pass refutes every cube exactly where
    the count has no RM, and otherwise stops at a cube with a model. What each pass
    reports refuted is: every cube it names has no model."""
    truth = random_rm(size, props, seed)
    traces = rm_walk_traces(truth, 300, seed=seed)
    problem = problem_of(truth, traces)
    answers = []
    for n in range(2, size + 1):
        plain = sat.decide({**problem, "n": n})
        for events in (1, 4):
            cubed = {**problem, "n": n, "cube_events": events}
            ahead, behind = [], []
            got = sat.decide(cubed, progress=ahead.append)
            assert got["sat"] == plain["sat"], f"{n} states, {events} cube events"
            below = [r["refuted_below"] for r in ahead]
            assert below[0] == 0 and below == sorted(below)
            if got["sat"]:
                rm = event_rm(got["transitions"], n, truth.propositions)
                assert misfits(rm, traces) == ([], [])
            helper = sat.help_refute({**cubed, "helper": True}, behind.append)
            assert (helper["sat_at"] is None) == (not plain["sat"])
            froms = [r["refuted_from"] for r in behind if "refuted_from" in r]
            assert froms == sorted(froms, reverse=True)
            if not plain["sat"]:
                assert helper["refuted_from"] == 0 and below[-1] > 0
                continue
            assert helper["refuted_from"] > helper["sat_at"]
            total = CubeTree(IDPool(), n, problem["events"], events).total
            assert _refuted(cubed, range(below[-1]))
            assert _refuted(cubed, range(helper["refuted_from"], total))
            assert not _refuted(cubed, range(helper["sat_at"], helper["sat_at"] + 1))
        answers.append(plain["sat"])
    assert answers[-1] and not answers[0]  # both outcomes were checked


@pytest.mark.parametrize("n,k,events", [(3, 3, 3), (6, 4, 4), (9, 9, 9), (12, 10, 10)])
def test_the_cube_tree_numbers_its_rows_in_order(n, k, events):
    """The tree's counts and numbers agree with its list of rows: a model's cube number
    is the index of the row it lies in."""
    pool = IDPool()
    tree = CubeTree(pool, n, k, events)
    rows = tree.cubes()
    assert tree.total == len(rows) == len(set(map(frozenset, rows)))
    for i, cube in enumerate(rows):
        assert tree.number(set(cube)) == i


class RowSolver:
    """A stand-in for CaDiCaL over u0's rows: its models are the rows of ``models``; it
    decides whole rows only (a beginning runs out of conflicts), and a failed solve's core
    is the first of ``nogoods`` within the assumptions (else all of them), as a solver's
    core names only the assumptions it needs."""

    def __init__(self, models: list[list[int]], nogoods: list[set[int]], depth: int) -> None:
        self.models, self.nogoods, self.depth = [set(m) for m in models], nogoods, depth
        self.model: set[int] | None = None

    def conf_budget(self, conflicts: int) -> None:
        pass

    def solve(self, assumptions: list[int]) -> bool:
        self.model = next((m for m in self.models if m >= set(assumptions)), None)
        self.core = next((g for g in self.nogoods if g <= set(assumptions)), assumptions)
        return self.model is not None

    def solve_limited(self, assumptions: list[int]) -> bool | None:
        return None if len(assumptions) < self.depth else self.solve(assumptions)

    def get_core(self) -> list[int]:
        return list(self.core)

    def get_model(self) -> list[int]:
        return sorted(self.model or ())


@pytest.mark.parametrize("every", [1, 5, 0])
def test_the_walks_find_the_first_and_last_models_and_refute_only_what_has_none(every):
    """Over a stand-in solver whose cores skip a middle event (u0 cannot stay on its
    events 0 and 2): the forward walk's model is the first row with one, the backward
    walk's the last, and what each reports refuted holds no model; with no model at all,
    both refute every row."""
    tree = CubeTree(IDPool(), 6, 4, 4)
    rows = tree.cubes()
    nogood = {tree.lit(0, 0), tree.lit(2, 0)}
    models = [i for i, row in enumerate(rows)
              if every and i % every == every - 1 and not nogood <= set(row)]
    ahead, behind = [], []
    solver = RowSolver([rows[i] for i in models], [nogood], tree.depth)
    found = forward(solver, tree, ahead.append)
    first = tree.number(solver.model) if found else None
    last = backward(RowSolver([rows[i] for i in models], [nogood], tree.depth), tree,
                    behind.append)
    below = [r["refuted_below"] for r in ahead]
    froms = [r["refuted_from"] for r in behind if "refuted_from" in r]
    assert below == sorted(below) and froms == sorted(froms, reverse=True)
    if not models:
        assert not found and last is None and below[-1] == tree.total and froms[-1] == 0
        assert passes_meet(ahead[-1], behind[-1])
        return
    assert first == models[0] and last == models[-1] and behind[-1] == {"sat_at": last}
    assert below[-1] <= first and (froms or [tree.total])[-1] > last


def test_the_passes_meet_where_every_cube_between_them_is_refuted():
    assert not passes_meet(None, None)
    assert not passes_meet({"refuted_below": 5}, None)
    assert not passes_meet({"refuted_below": 5}, {"sat_at": 7})
    assert not passes_meet({"refuted_below": 5}, {"refuted_from": 6})
    assert passes_meet({"refuted_below": 6}, {"refuted_from": 6})
    assert passes_meet(None, {"refuted_from": 0})
    assert not passes_meet(None, {"refuted_from": 1})


def test_learnrm_learns_the_same_rm_with_and_without_the_helper():
    kw = dict(propositions=TRUTH.propositions, slice_conflicts=1)
    helped = learn_rm(TRACES, cube_helper=True, **kw)
    alone = learn_rm(TRACES, cube_helper=False, **kw)
    whole = learn_rm(TRACES, cube_events=0, **kw)
    assert helped.rm == alone.rm
    assert [c.sat for c in helped.calls] == [c.sat for c in alone.calls]
    assert [c.sat for c in whole.calls] == [c.sat for c in alone.calls]
    assert helped.rm.n_states == whole.rm.n_states == TRUTH.n_states
    assert misfits(helped.rm, TRACES) == ([], [])


def test_the_helper_alone_refutes_a_count(monkeypatch):
    """With the count's own CaDiCaL stuck (a process that reports the start of its
    forward pass, then only sleeps), the helper's backward pass settles every
    unsatisfiable count handed over, and nothing is left running."""
    started: list[sat.Pending] = []
    script = ('import json, time; print(json.dumps({"progress": {"refuted_below": 0}}), '
              'flush=True); time.sleep(60)')

    def stuck(inducer, n):
        started.append(sat.Pending({}, [sys.executable, "-c", script]))
        return started[-1]

    monkeypatch.setattr(handover_module, "start", stuck)
    monkeypatch.setattr(handover_module, "usable_cpus", lambda: 2)
    res = learn_rm(TRACES, propositions=TRUTH.propositions, slice_conflicts=1,
                   head_start=False, cube_helper=True, max_states=TRUTH.n_states - 1,
                   timeout=60)
    assert res.status == "max_states" and not any(c.sat for c in res.calls)
    # every count handed over (to the stuck process) was refuted by the helper
    assert started and sum(c.helped for c in res.calls) == len(started)
    assert all(p.done() for p in started)


def test_no_helper_before_the_forward_pass(monkeypatch):
    """A count's CaDiCaL that never gets past its degree rungs (a process that only
    sleeps) gets no helper: the count runs out of time instead."""
    helpers = []
    monkeypatch.setattr(handover_module, "start", lambda inducer, n: sat.Pending(
        {}, [sys.executable, "-c", "import time; time.sleep(60)"]))
    real = handover_module.sat_start
    monkeypatch.setattr(handover_module, "sat_start",
                        lambda problem: helpers.append(problem) or real(problem))
    monkeypatch.setattr(handover_module, "usable_cpus", lambda: 2)
    res = learn_rm(TRACES, propositions=TRUTH.propositions, slice_conflicts=1,
                   head_start=False, cube_helper=True, timeout=2)
    assert res.status == "timeout" and not helpers


def test_no_helper_without_a_free_core(monkeypatch):
    inducer = Inducer(TRUTH.propositions)
    monkeypatch.setattr(handover_module, "usable_cpus", lambda: 1)
    assert not handover_module.core_free(inducer, 3)
    monkeypatch.setattr(handover_module, "usable_cpus", lambda: 2)
    assert handover_module.core_free(inducer, 3)
    busy = sat.Pending({}, [sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        inducer.search.ahead[4] = busy
        assert not handover_module.core_free(inducer, 3)
    finally:
        busy.close()
    assert handover_module.core_free(inducer, 3)  # that head start has ended


@pytest.mark.parametrize("events", [-1, 1.5, "4"])
def test_bad_cube_events_are_one_clear_error(events):
    with pytest.raises(ValueError, match="cube_events must be an integer >= 0"):
        Inducer(TRUTH.propositions, cube_events=events)
