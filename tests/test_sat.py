"""The hand-over's CNF solver (deeprm.induction.sat): it must answer as clingo on rm.lp
does, its models must be RMs that fit every trace, and LearnRM must learn as minimal an RM
with it as without it."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import pytest

import deeprm.induction.handover as handover_module
from deeprm.induction import sat
from deeprm.induction.decode import event_rm
from deeprm.induction.inducer import Inducer, learn_rm
from deeprm.induction.solver import Solver
from deeprm.induction.synthetic import random_rm, rm_walk_traces
from deeprm.induction.traces import TraceSet, misfits
from deeprm.rm import RewardMachine, equivalent
from deeprm.rm.machine import Edge

ROOT = Path(__file__).resolve().parents[1]

TRUTH = random_rm(6, 7, seed=0)
# the largest random problem of the parametrised checks: 3-6 s each, so run with `-m slow`
BIGGEST = pytest.param(6, 7, 0, marks=pytest.mark.slow)
TRACES = rm_walk_traces(TRUTH, 500, seed=0)  # needs all 6 states (README's rand-6-s0)
# an RM with a two-event edge: its walks carry the label {a, b}
PAIR = RewardMachine(("a", "b", "c", "d"), ("u0", "u1", "u2", "uA"), "u0", "uA", (
    Edge("u0", "u1", ("a", "b")), Edge("u1", "u2", ("c",)), Edge("u2", "uA", ("d",)),
    Edge("u2", "u0", ("a", "!d"))))
PAIR_TRACES = rm_walk_traces(PAIR, 400, p_goal_bias=0.3, seed=0)


def inducer_with(traces, propositions) -> Inducer:
    inducer = Inducer(propositions)
    inducer.add(traces)
    return inducer


@pytest.mark.parametrize("symmetry", ["bfs", "first-use"])
@pytest.mark.parametrize("size,props,seed", [(4, 6, 1), (5, 6, 2), BIGGEST])
def test_the_cnf_answers_as_clingo_does(size, props, seed, symmetry):
    truth = random_rm(size, props, seed)
    inducer = inducer_with(rm_walk_traces(truth, 300, seed=seed), truth.propositions)
    inducer.symmetry = symmetry
    problem = sat.event_problem(inducer.tree, inducer.propositions)
    answers = []
    for n in range(2, size + 1):
        clingo_side = Solver(inducer, n)
        clingo_side.ground(inducer.tree.examples())
        expected = clingo_side.solve(None, False, None)[0]
        got = sat.solve({**problem, "n": n, "symmetry": symmetry})
        assert got["sat"] == expected, f"{n} states"
        answers.append(got["sat"])
    assert answers[-1] and not answers[0]  # both outcomes were checked


def test_the_cnf_numbers_the_events_on_the_most_tree_edges_first():
    traces = TraceSet(("a", "b", "c"))
    traces.add_goal([{"c"}, {"c"}, {"b"}, {"a"}])
    traces.add_incomplete([{"c"}, {"c"}, {"c"}])  # tree edges: c 3, b 1, a 1
    tree = inducer_with(traces, ("a", "b", "c")).tree
    problem = sat.event_problem(tree, ("a", "b", "c"))
    assert problem["order"] == [2, 0, 1]  # ties by index
    assert problem["via"] == [-1, 0, 0, 2, 1, 0]  # c -> 0, a -> 1, b -> 2
    assert sat.with_order(problem, [0, 1, 2])["via"] == [-1, 2, 2, 1, 0, 2]
    with pytest.raises(ValueError, match="order must list the events"):
        sat.with_order(problem, [2, 0])


@pytest.mark.parametrize("size,props,seed", [(5, 6, 2), BIGGEST])
def test_any_event_numbering_gives_the_same_answers_and_fitting_rms(size, props, seed):
    truth = random_rm(size, props, seed)
    traces = rm_walk_traces(truth, 300, seed=seed)
    inducer = inducer_with(traces, truth.propositions)
    problem = sat.event_problem(inducer.tree, inducer.propositions)
    assert problem["order"] != sorted(problem["order"])  # a real renumbering is tested
    for order in (problem["order"], range(props), problem["order"][::-1]):
        numbered = sat.with_order(problem, order)
        for n in range(size - 2, size + 1):
            answer = sat.decide({**numbered, "n": n})
            assert answer["sat"] == (n == size), f"{n} states, order {list(order)}"
        rm = event_rm(answer["transitions"], size, inducer.propositions)
        assert misfits(rm, traces) == ([], [])


@pytest.mark.parametrize("symmetry", ["bfs", "first-use", "none"])
def test_at_least_one_state_per_node_answers_as_exactly_one(symmetry):
    """The default CNF asks each tree node for at least one state; its answers, and its
    models' fit, must be those of the exactly-one CNF, with fewer variables."""
    size = 5
    truth = random_rm(size, 6, seed=2)
    traces = rm_walk_traces(truth, 300, seed=2)
    inducer = inducer_with(traces, truth.propositions)
    problem = {**sat.event_problem(inducer.tree, inducer.propositions), "symmetry": symmetry}
    for n in range(size - 2, size + 1):
        alo = sat.decide({**problem, "n": n})
        eo = sat.decide({**problem, "n": n, "node_states": "exactly-one"})
        assert alo["sat"] == eo["sat"] == (n == size), f"{n} states"
        assert alo["clauses"] < eo["clauses"] and alo["vars"] <= eo["vars"]
    assert alo["vars"] < eo["vars"]  # at n = 5 the at-most-one needs a counter
    rm = event_rm(alo["transitions"], size, inducer.propositions)
    assert misfits(rm, traces) == ([], [])
    with pytest.raises(ValueError, match="node_states must be one of"):
        sat.decide({**problem, "n": 3, "node_states": "exactly-two"})


def test_a_cnf_model_is_an_rm_that_fits_every_trace():
    inducer = inducer_with(TRACES, TRUTH.propositions)
    answer = sat.solve({**sat.event_problem(inducer.tree, inducer.propositions), "n": 6})
    assert answer["sat"] and answer["transitions"]
    rm = event_rm(answer["transitions"], 6, inducer.propositions)
    assert rm.n_states == 6
    assert misfits(rm, TRACES) == ([], [])


def out_degrees(transitions: list[list[int]]) -> list[int]:
    """How many events move each state (a transition ``[u, a, w]`` is one, ``w != u``)."""
    moves: dict[int, int] = {}
    for u, _, _ in transitions:
        moves[u] = moves.get(u, 0) + 1
    return sorted(moves.values())


@pytest.mark.parametrize("size,props,seed", [(4, 6, 1), (5, 6, 2), BIGGEST])
def test_out_degree_rungs_keep_every_answer(size, props, seed):
    """Bounds first (search.solve_by_degree), then none: the same answer at every count, a
    model that fits, found under its bound where it says so; a bound no RM meets (0) or a
    rung out of conflicts (50) falls through to the unbounded search."""
    truth = random_rm(size, props, seed)
    traces = rm_walk_traces(truth, 300, seed=seed)
    problem = sat.event_problem(inducer_with(traces, truth.propositions).tree,
                                truth.propositions)
    widest = max(Counter(e.src for e in truth.edges).values())  # the truth's out-degree
    bounds = []
    for n in range(2, size + 1):
        plain = sat.decide({**problem, "n": n})
        for rungs in ([[0, 10**6]], [[1, 50], [2, 50]], [[widest, 10**6]]):
            got = sat.decide({**problem, "n": n, "degree_rungs": rungs})
            assert got["sat"] == plain["sat"], f"{n} states, rungs {rungs}"
            if got["sat"]:
                rm = event_rm(got["transitions"], n, truth.propositions)
                assert misfits(rm, traces) == ([], [])
                if got["bound"] is not None:
                    assert max(out_degrees(got["transitions"])) <= got["bound"]
            bounds.append((n, rungs[0][0], got["bound"]))
    assert (size, 0, None) in bounds  # no RM has every state stay on every event
    assert (size, widest, widest) in bounds  # the truth meets its own out-degree
    assert not plain["sat"] or plain["bound"] is None


def test_learnrm_learns_the_same_size_with_and_without_degree_rungs(monkeypatch):
    cnf_calls = spy(monkeypatch, "sat_start")
    kw = dict(propositions=TRUTH.propositions, slice_conflicts=1)
    with_rungs, without = learn_rm(TRACES, **kw), learn_rm(TRACES, degree_rungs=(), **kw)
    assert [c[0]["degree_rungs"] for c in cnf_calls][:1] == [[[2, 10_000], [3, 50_000],
                                                              [4, 50_000]]]
    assert cnf_calls[-1][0]["degree_rungs"] == []
    assert [c.sat for c in with_rungs.calls] == [c.sat for c in without.calls]
    assert with_rungs.rm.n_states == without.rm.n_states == TRUTH.n_states
    assert misfits(with_rungs.rm, TRACES) == ([], [])


@pytest.mark.parametrize("rungs", [((2,),), ((-1, 100),), ((2, 0),), ((2.5, 100),)])
def test_bad_degree_rungs_are_one_clear_error(rungs):
    with pytest.raises(ValueError, match="degree_rungs must be \\(K, conflicts\\) pairs"):
        Inducer(TRUTH.propositions, degree_rungs=rungs)


def test_the_deadline_kills_the_subprocess():
    inducer = inducer_with(TRACES, TRUTH.propositions)
    problem = {**sat.event_problem(inducer.tree, inducer.propositions), "n": 5}
    t0 = time.perf_counter()
    assert sat.solve(problem, deadline=t0) is None
    assert sat.solve(problem, stop=lambda: True) is None
    assert time.perf_counter() - t0 < 5


def test_multi_event_labels_are_one_clear_error():
    inducer = inducer_with(PAIR_TRACES, PAIR.propositions)
    assert not sat.single_events(inducer.tree)
    with pytest.raises(ValueError, match="single-event labels only"):
        sat.event_problem(inducer.tree, inducer.propositions)


def spy(monkeypatch, name: str) -> list:
    """Record the calls of ``deeprm.induction.handover``'s ``name`` (and still make them)."""
    calls, real = [], getattr(handover_module, name)

    def wrapped(*args, **kwargs):
        calls.append(args)
        return real(*args, **kwargs)

    monkeypatch.setattr(handover_module, name, wrapped)
    return calls


@pytest.mark.parametrize("full_solver", [  # clingo, not the default here: ~9 s
    "cadical", pytest.param("clingo", marks=pytest.mark.slow)])
def test_every_count_handed_over_learns_the_minimal_rm(full_solver, monkeypatch):
    # slice_conflicts=1: every count not settled without a conflict on the subset is
    # handed over to the solver on all examples
    cnf_calls = spy(monkeypatch, "sat_start")
    kw = dict(propositions=TRUTH.propositions, slice_conflicts=1, full_solver=full_solver)
    first, again = learn_rm(TRACES, **kw), learn_rm(TRACES, **kw)
    assert bool(cnf_calls) == (full_solver == "cadical")
    assert first.status == "ok" and first.rm.n_states == 6
    assert [c.sat for c in first.calls] == [False] * 4 + [True]
    assert equivalent(first.rm, TRUTH, labels="events")[0]
    assert first.rm == again.rm  # deterministic


def test_multi_event_traces_are_handed_over_to_clingo(monkeypatch):
    cnf_calls = spy(monkeypatch, "sat_start")
    handed = learn_rm(PAIR_TRACES, propositions=PAIR.propositions, slice_conflicts=1)
    assert any(c.handed_over for c in handed.calls) and not cnf_calls  # to clingo
    assert handed.status == "ok" and handed.rm.n_states == 4
    assert misfits(handed.rm, PAIR_TRACES) == ([], [])


def test_an_unknown_full_solver_is_one_clear_error():
    with pytest.raises(ValueError, match="full_solver must be one of cadical, clingo"):
        Inducer(TRUTH.propositions, full_solver="kissat")


def test_a_failing_subprocess_is_one_clear_error():
    with pytest.raises(RuntimeError, match=r"python -m deeprm.induction.sat\) failed"):
        sat.solve({"parent": [-1], "via": [-1], "accept": [], "events": 1})  # no "n"


def _children(pid: int) -> list[int]:
    """The live (not zombie) processes whose parent is ``pid`` (Linux /proc)."""
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if fields[0] not in "ZX" and int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


def _cpu_seconds(pid: int) -> float:
    """CPU seconds (user + system) process ``pid`` has used; inf once it is gone."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return float("inf")
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state not in "ZX"  # a zombie is dead, waiting for a (maybe absent) reaper


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_solver_subprocesses_die_with_a_killed_parent(tmp_path):
    # rand-10-s1 (benchmarks/induction.py): CaDiCaL takes over a second or two in
    path = tmp_path / "rand-10-s1.jsonl"
    rm_walk_traces(random_rm(10, 9, seed=1), 500, seed=1).save(path)
    proc = subprocess.Popen([sys.executable, "-m", "deeprm.induction", str(path)], cwd=ROOT,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    stopped: list[int] = []
    try:
        until = time.monotonic() + 120
        while not stopped and time.monotonic() < until and proc.poll() is None:
            time.sleep(0.05)
            kids = _children(proc.pid)
            if not kids:
                continue
            # past its start-up (imports, then the death signal set in its entry point):
            # a second of CPU, however loaded the machine is
            start = time.monotonic() + 60
            while min(map(_cpu_seconds, kids)) < 1.0 and time.monotonic() < start:
                time.sleep(0.05)
            # stopped, a child cannot die of its next write to the dead parent's pipe (one
            # deep in a hard cube writes nothing for many seconds); SIGKILL still ends it
            for k in sorted(set(kids) | set(_children(proc.pid))):
                try:
                    os.kill(k, signal.SIGSTOP)
                    stopped.append(k)
                except ProcessLookupError:  # done already (a head start not needed)
                    pass
        assert stopped, "no solver subprocess started"
    finally:
        proc.kill()
        proc.wait()
    until = time.monotonic() + 1.0
    while any(map(_alive, stopped)) and time.monotonic() < until:
        time.sleep(0.02)
    left = [k for k in stopped if _alive(k)]
    for k in left:  # not to leave them behind whatever the outcome
        os.kill(k, signal.SIGKILL)
    assert not left, f"solver subprocesses {left} outlived their killed parent by 1 s"


@pytest.mark.parametrize("seed", [0, 1])
def test_both_hand_over_backends_learn_a_minimal_rm_that_fits(seed):
    """The CountSolver back-ends (handover.BACKENDS): CaDiCaL on the CNF and clingo on
    rm.lp settle every handed-over count alike, so both learn RMs of the same (minimal)
    size that fit every example; multi-event labels go to clingo whatever is asked."""
    handover = handover_module
    truth = random_rm(5, 5, seed=seed)
    traces = rm_walk_traces(truth, 300, seed=seed)
    got = {name: Inducer(truth.propositions, slice_conflicts=1, full_solver=name,
                         head_start=False, cube_helper=False).learn(traces)
           for name in handover.BACKENDS}
    assert {r.status for r in got.values()} == {"ok"}
    assert len({r.rm.n_states for r in got.values()}) == 1
    assert all(misfits(r.rm, traces) == ([], []) for r in got.values())
    inducer = Inducer(("a", "b"), full_solver="cadical")
    inducer.add(TraceSet.loads('{"outcome": "goal", "labels": [["a", "b"]]}\n'))
    assert not handover.BACKENDS["cadical"].usable(inducer)
    assert handover.BACKENDS["clingo"].usable(inducer)
