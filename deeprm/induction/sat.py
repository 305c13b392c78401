"""LearnRM's hand-over solver for single-event traces: "is there an RM with n states?" as
CNF, decided by CaDiCaL (python-sat) in a subprocess.

When a counterexample-guided round on the subset uses up its slice, a solver on *all*
examples settles the state count (``inducer.Inducer``). Where every label is one event (the
label-level walks and random RMs of ``benchmarks/induction.py``), that solver is this one by
default (``Inducer(full_solver="cadical")``): on the refutations of
``benchmarks/refute.py`` CaDiCaL was faster than clasp on ``rm.lp``, with fewer conflicts,
and clasp on this very CNF needed more conflicts still, so the gain is the solver's
(docs/decisions.md). CaDiCaL is deterministic, so the
same traces still give the same RM. It runs in a subprocess (``python -m
deeprm.induction.sat``, JSON on stdin and stdout) because python-sat's CaDiCaL cannot be
interrupted: the deadline kills the process. :func:`start` returns a :class:`Pending`
handle, so that the inducer can start CaDiCaL before it knows it needs the answer
(``Inducer(head_start=True)``); :func:`solve` starts and waits. With
``"optimise_conflicts"``, a model is followed by models with ever fewer edges, on all
examples (``induction.search.fewest_edges``); each is written out as found, so a deadline
during that search still gets the best model so far.

With one event per label, rm.lp's machine reduces to a transition choice per (state,
event): an edge's conjunction needs a positive literal and fires on a single event only if
that literal is the event (negative literals never matter on single events, and can always
make two edges with different events exclusive), so

* ``d(u, a, w)``: event ``a`` takes non-final state ``u`` to ``w`` (``w = u``: no edge takes
  it, stay); exactly one ``w`` per ``(u, a)``;
* one edge per ordered pair of states: at most one event takes ``u`` to a given ``w != u``;
* ``x(v, u)``: prefix-tree node ``v`` is in state ``u``: at least one; the root in u0; goal
  nodes in uA (the last state), every other node not in uA (uA is absorbing);
* ``x(p, u) & d(u, a, w) -> x(c, w)`` for every tree edge ``p -a-> c``;
* unless ``"suffix_pairs": false`` (``Inducer(suffix_pairs=False)``), no
  state holds both nodes of a suffix pair (``induction.cnf.pairs_of``: the same two or
  more events take one node to a goal node and the other to a node that is not one).
  They keep every answer: an RM in one state at both would be in one state at both ends,
  so the run of any RM that fits the examples keeps them, and a node's other ``x`` can be
  dropped (below). The transition clauses reach such a pair only by deciding the
  transitions between, and the examples tell states apart only through their goal
  traces; with these clauses CaDiCaL finds models it did not find without them
  (docs/decisions.md);
* unless ``"unread_stay": false``, an event that no tree node in ``u`` reads leaves ``u``
  where it is (``induction.cnf.unread_stays``): the examples never see such a
  transition, and left free it lets one run of the tree be numbered in several ways;
* symmetry breaking as rm.lp's: ``"bfs"`` (its default) numbers u1 .. u(n-2) in
  breadth-first order of the RM (a state's parent is its smallest predecessor; parents
  non-decreasing; siblings ordered by their edge's event; unused states last, without
  edges), ``"first-use"`` in order of first use along the node order (value precedence),
  ``"none"`` without (for measurements: LearnRM always breaks the symmetry).

A node needs *at least* one state, not exactly one: the implications along the tree edges
force every node's true state (the run of the RM that ``d`` defines) from the root down, so
a node's other ``x`` can only add constraints, and any model's ``d`` is an RM that fits the
examples. Without the at-most-one (a sequential counter per node) the CNF has about half
the variables, and CaDiCaL's hard refutations came faster (docs/decisions.md);
``"node_states": "exactly-one"`` in the problem gives
the former CNF. With at least one state a node, the tree nodes with equal subtrees (the
same events to the same kinds all the way down: ``induction.cnf.subtree_classes``) share
their ``x``, which then says that some node of the class is in ``u`` (``"shared_subtrees":
false`` gives each node its own): the examples constrain a node only through its subtree.

The CNF numbers the events by how many tree edges carry them, most first
(:func:`event_problem`), so the breadth-first order's siblings, and CaDiCaL's variables,
follow the events' frequency (rm.lp orders siblings by proposition index). Any numbering
breaks the same symmetry; this one gave CaDiCaL's hard refutations fewer conflicts than
the propositions' own order, and the reverse of it more (docs/decisions.md).
:func:`decide` answers in the propositions' indices.

The problem (:func:`event_problem`) is ``{"parent": [...], "via": [...], "accept": [...],
"events": k, "order": [...]}`` (``parent[c]``, ``via[c]``: node ``c``'s parent and the
number of its event; node 0 is the root; ``order[i]``: the proposition index of event
number ``i``) plus ``"n"`` and, optional, ``"symmetry"``, ``"solver"``, ``"node_states"``,
``"suffix_pairs"`` (default true), ``"shared_subtrees"`` (default true: above),
``"unread_stay"`` (default true: above),
``"degree_rungs"`` (``[[K, conflicts], ...]``, default none:
:func:`~deeprm.induction.search.solve_by_degree`), ``"cube_events"`` (default 0: one search;
``induction.cubes``), ``"helper"`` (the cubes' backward pass instead:
:func:`help_refute`) and ``"optimise_conflicts"``;
:func:`decide` answers ``{"sat", "seconds", "conflicts", "vars", "clauses", "transitions",
"edges", "bound", "optimal", "optimise_conflicts", "optimise_seconds"}``, ``transitions`` a
list of ``[u, a, w]`` (``w != u``; ``a`` a proposition index) when satisfiable, ``bound``
the out-degree bound its model was found under (None: none), ``optimal`` whether the edge
search proved its count the fewest (None without the search). Progress reports of the
cubes' passes come as lines ``{"progress": {...}}`` before the answer
(:attr:`Pending.progress`).
"""

from __future__ import annotations

import json
import sys
import time
from collections import Counter
from collections.abc import Callable
from typing import TYPE_CHECKING

from deeprm.induction.cnf import encode
from deeprm.induction.cubes import CubeTree, backward
from deeprm.induction.pending import Pending, die_with_parent
from deeprm.induction.search import fewest_edges, solve_by_degree
from deeprm.induction.tree import PrefixTree

if TYPE_CHECKING:
    from pysat.formula import IDPool

__all__ = ["Pending", "decide", "event_problem", "help_refute", "single_events", "solve",
           "start", "with_order"]


def single_events(tree: PrefixTree) -> bool:
    """Whether every label in ``tree`` is one event (what this encoding covers)."""
    return all(len(label) == 1 for label in tree.labels)


def event_problem(tree: PrefixTree, propositions: tuple[str, ...]) -> dict:
    """The tree as :func:`decide` reads it; an error unless every label is one event."""
    multi = [sorted(lab) for lab in tree.labels if len(lab) != 1]
    if multi:
        raise ValueError(f"the plain-SAT encoding covers single-event labels only; these "
                         f"traces have labels such as {multi[0]}")
    index = {p: i for i, p in enumerate(propositions)}
    via = [-1] + [index[next(iter(tree.labels[tree.via[c]]))] for c in range(1, tree.n_nodes)]
    k, edges = len(propositions), Counter(via[1:])
    by_index = {"parent": tree.parent, "via": via, "accept": sorted(tree.accept),
                "events": k, "order": list(range(k))}
    return with_order(by_index, sorted(range(k), key=lambda a: (-edges[a], a)))


def with_order(problem: dict, order: list[int]) -> dict:
    """``problem`` with its events numbered in ``order`` (proposition indices: ``order[i]``
    is event number ``i``), e.g. ``range(k)`` for the propositions' own order."""
    order = list(order)
    if sorted(order) != list(range(problem["events"])):
        raise ValueError(f"order must list the events 0 .. {problem['events'] - 1} once "
                         f"each, got {order}")
    number = {a: i for i, a in enumerate(order)}
    via = [-1] + [number[problem["order"][v]] for v in problem["via"][1:]]
    return {**problem, "via": via, "order": order}


def decide(data: dict, better: Callable[[dict], None] | None = None,
           progress: Callable[[dict], None] | None = None) -> dict:
    """Solve one problem (module docstring) to the end; the answer as a dict. With
    ``"optimise_conflicts": C`` (C > 0), a model is followed by models with fewer edges
    (:func:`~deeprm.induction.search.fewest_edges`, C conflicts in all); ``better(answer)``
    hears of each model before the last, as a provisional answer. With
    ``"cube_events": E`` (E > 0, breadth-first symmetry only) the search without a bound
    goes through ``induction.cubes``' cubes, reporting to ``progress``; with ``"helper":
    true`` it is that module's backward pass alone (:func:`help_refute`)."""
    from pysat.solvers import Solver

    if data.get("helper"):
        return help_refute(data, progress)
    n, k = data["n"], data["events"]
    clauses, pool = _encode(data)
    order = data.get("order", range(k))  # event number -> proposition index
    budget = data.get("optimise_conflicts", 0)
    t0 = time.perf_counter()

    def answer(sat: bool, true: set[int], optimal: bool | None, spent: int | None) -> dict:
        try:
            conflicts = solver.accum_stats()["conflicts"] - (spent or 0)
        except (NotImplementedError, KeyError, TypeError):  # e.g. Kissat's binding
            conflicts = None
        transitions = [[u, order[a], w] for u in range(n - 1) for a in range(k)
                       for w in range(n) if w != u and pool.id(("d", u, a, w)) in true]
        return {"sat": sat, "seconds": seconds, "conflicts": conflicts, "vars": pool.top,
                "clauses": len(clauses), "transitions": transitions if sat else None,
                "edges": len(transitions) if sat else None, "bound": bound, "optimal": optimal,
                "optimise_conflicts": spent, "optimise_seconds":
                    None if spent is None else time.perf_counter() - t0 - seconds}

    with Solver(name=data.get("solver", "cadical195"), bootstrap_with=clauses) as solver:
        sat, bound = solve_by_degree(solver, pool, n, k,
                                     [tuple(r) for r in data.get("degree_rungs", [])],
                                     _cubes(data, pool), progress)
        seconds = time.perf_counter() - t0
        true = {lit for lit in solver.get_model() or () if lit > 0} if sat else set()
        if not (sat and budget):
            return answer(sat, true, None, None)
        if better is not None:
            better(answer(True, true, False, 0))
        try:
            true, optimal, spent = fewest_edges(
                solver, pool, n, k, true, budget, better and (
                    lambda model: better(answer(True, model, False, 0))))
        except NotImplementedError:  # a solver without conflict budgets: no edge search
            return answer(True, true, None, None)
        return answer(True, true, optimal, spent)


def _encode(data: dict):
    return encode(data["parent"], data["via"], set(data["accept"]), data["events"], data["n"],
                  data.get("symmetry", "bfs"), data.get("node_states", "at-least-one"),
                  data.get("suffix_pairs", True), data.get("shared_subtrees", True),
                  data.get("unread_stay", True))


def _cubes(data: dict, pool: IDPool) -> CubeTree | None:
    events = data.get("cube_events", 0)
    if not events or data.get("symmetry", "bfs") != "bfs":
        return None
    return CubeTree(pool, data["n"], data["events"], events)


def help_refute(data: dict, progress: Callable[[dict], None] | None = None) -> dict:
    """The helper's backward pass over the problem's cubes (``induction.cubes.backward``;
    ``"cube_events"`` as :func:`decide`'s, no rungs): ``{"helper": true, "sat_at",
    "refuted_from", "seconds"}``, ``sat_at`` None where every cube is refuted."""
    from pysat.solvers import Solver

    clauses, pool = _encode(data)
    cubes = _cubes(data, pool) or CubeTree(pool, data["n"], data["events"], 0)
    t0, last = time.perf_counter(), {"refuted_from": cubes.total}

    def report(what: dict) -> None:
        last.update(what)
        if progress is not None:
            progress(what)

    with Solver(name=data.get("solver", "cadical195"), bootstrap_with=clauses) as solver:
        sat_at = backward(solver, cubes, report)
    return {"helper": True, "sat_at": sat_at, "refuted_from": last["refuted_from"],
            "seconds": time.perf_counter() - t0}


def start(problem: dict) -> Pending:
    """Start deciding ``problem`` (module docstring) in a subprocess; see :class:`Pending`."""
    return Pending(problem)


def solve(problem: dict, deadline: float | None = None,
          stop: Callable[[], bool] | None = None) -> dict | None:
    """:func:`decide` in a subprocess of this interpreter; None if ``deadline`` (a
    ``time.perf_counter()`` value) or ``stop()`` comes first with no model yet (the
    subprocess is killed; a provisional model is returned as :meth:`Pending.result`)."""
    pending = start(problem)
    try:
        return pending.result(deadline, stop)
    finally:
        pending.close()


def _emit(answer: dict) -> None:
    print(json.dumps(answer), flush=True)


def main() -> None:
    die_with_parent()  # a parent killed outright cannot kill its solver: the kernel does
    _emit(decide(json.load(sys.stdin), better=_emit,
                 progress=lambda report: _emit({"progress": report})))


if __name__ == "__main__":
    main()
