"""LearnRM's hand-over solver for single-event traces: "is there an RM with n states?" as
CNF, decided by CaDiCaL (python-sat) in a subprocess.

When a counterexample-guided round on the subset uses up its slice, a solver on *all*
examples settles the state count (``inducer.Inducer``). Where every label is one event (the
label-level walks and random RMs of ``benchmarks/induction.py``), that solver is this one by
default (``Inducer(full_solver="cadical")``): on the refutations of
``benchmarks/refute.py`` CaDiCaL was 2.3-3.9x faster than clasp on ``rm.lp``, with fewer
conflicts, and clasp on this very CNF needed more conflicts still, so the gain is the
solver's (README, Learning reward machines). CaDiCaL is deterministic, so the
same traces still give the same RM. It runs in a subprocess (``python -m
deeprm.induction.sat``, JSON on stdin and stdout) because python-sat's CaDiCaL cannot be
interrupted: the deadline kills the process. :func:`start` returns a :class:`Pending`
handle, so that the inducer can start CaDiCaL before it knows it needs the answer
(``Inducer(head_start=True)``); :func:`solve` starts and waits.

With one event per label, rm.lp's machine reduces to a transition choice per (state,
event): an edge's conjunction needs a positive literal and fires on a single event only if
that literal is the event (negative literals never matter on single events, and can always
make two edges with different events exclusive), so

* ``d(u, a, w)``: event ``a`` takes non-final state ``u`` to ``w`` (``w = u``: no edge takes
  it, stay); exactly one ``w`` per ``(u, a)``;
* one edge per ordered pair of states: at most one event takes ``u`` to a given ``w != u``;
* ``x(v, u)``: prefix-tree node ``v`` is in state ``u``: exactly one; the root in u0; goal
  nodes in uA (the last state), every other node not in uA (uA is absorbing);
* ``x(p, u) & d(u, a, w) -> x(c, w)`` for every tree edge ``p -a-> c``;
* symmetry breaking as rm.lp's: ``"bfs"`` (its default) numbers u1 .. u(n-2) in
  breadth-first order of the RM (a state's parent is its smallest predecessor; parents
  non-decreasing; siblings ordered by their edge's event; unused states last, without
  edges), ``"first-use"`` in order of first use along the node order (value precedence),
  ``"none"`` without (for measurements: LearnRM always breaks the symmetry).

The CNF numbers the events by how many tree edges carry them, most first
(:func:`event_problem`), so the breadth-first order's siblings, and CaDiCaL's variables,
follow the events' frequency (rm.lp orders siblings by proposition index). Any numbering
breaks the same symmetry; this one gave CaDiCaL's hard refutations fewer conflicts than
the propositions' own order, and the reverse of it more (README, Learning reward
machines). :func:`decide` answers in the propositions' indices.

The problem (:func:`event_problem`) is ``{"parent": [...], "via": [...], "accept": [...],
"events": k, "order": [...]}`` (``parent[c]``, ``via[c]``: node ``c``'s parent and the
number of its event; node 0 is the root; ``order[i]``: the proposition index of event
number ``i``) plus ``"n"``, ``"symmetry"`` and ``"solver"``; :func:`decide` answers
``{"sat", "seconds", "conflicts", "vars", "clauses", "transitions"}``, the last a list of
``[u, a, w]`` (``w != u``; ``a`` a proposition index) when satisfiable.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from collections import Counter
from collections.abc import Callable
from pathlib import Path

from deeprm.induction.tree import PrefixTree

POLL = 0.02  # seconds between checks of the subprocess, the deadline and ``stop``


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


def encode(parent: list[int], via: list[int], accept: set[int], k: int, n: int,
           symmetry: str = "bfs"):
    """The CNF (a list of clauses) and its variable pool for ``n`` states."""
    from pysat.card import CardEnc, EncType
    from pysat.formula import IDPool

    pool, clauses = IDPool(), []
    final, nonfinal = n - 1, range(n - 1)

    def x(v: int, u: int) -> int:
        return pool.id(("x", v, u))

    def d(u: int, a: int, w: int) -> int:
        return pool.id(("d", u, a, w))

    def exactly_one(lits: list[int]) -> None:
        clauses.extend(CardEnc.equals(lits=lits, bound=1, vpool=pool,
                                      encoding=EncType.seqcounter).clauses)

    nodes = len(parent)
    for v in range(nodes):
        if v in accept:
            clauses.append([x(v, final)])
        else:
            exactly_one([x(v, u) for u in nonfinal])
    clauses.append([x(0, 0)])
    for u in nonfinal:
        for a in range(k):
            exactly_one([d(u, a, w) for w in range(n)])
        for w in range(n):
            if w != u:
                lits = [d(u, a, w) for a in range(k)]
                clauses.extend(CardEnc.atmost(lits=lits, bound=1, vpool=pool,
                                              encoding=EncType.pairwise).clauses)
    for c in range(1, nodes):
        p, a = parent[c], via[c]
        for u in nonfinal:
            for w in range(n):
                if (w == final) != (c in accept):
                    clauses.append([-x(p, u), -d(u, a, w)])  # c's kind forbids w
                else:
                    clauses.append([-x(p, u), -d(u, a, w), x(c, w)])
    if symmetry == "bfs":
        clauses += bfs_order(pool, d, k, n)
    elif symmetry == "first-use":
        clauses += first_use_order(pool, x, [v for v in range(nodes) if v not in accept], n)
    elif symmetry != "none":
        raise ValueError(f"symmetry must be bfs, first-use or none, got {symmetry!r}")
    return clauses, pool


def bfs_order(pool, d, k: int, n: int) -> list[list[int]]:
    """rm.lp's ``firstuse = 0`` over the non-final states 1 .. n-2."""
    inner = range(n - 1)
    clauses = []

    def t(u: int, w: int) -> int:  # some event takes u to w
        return pool.id(("t", u, w))

    def par(w: int, u: int) -> int:  # u is w's smallest predecessor
        return pool.id(("par", w, u))

    def used(w: int) -> int:
        return pool.id(("used", w))

    for u in inner:
        for w in inner:
            if u != w:
                events = [d(u, a, w) for a in range(k)]
                clauses += [[-t(u, w)] + events] + [[-e, t(u, w)] for e in events]
    for w in range(1, n - 1):
        for u in range(w):
            clauses += [[-par(w, u), t(u, w)], [par(w, u), -t(u, w)] + [t(j, w) for j in range(u)]]
            clauses += [[-par(w, u), -t(j, w)] for j in range(u)]
        clauses += [[-used(w)] + [par(w, u) for u in range(w)]]
        clauses += [[used(w), -par(w, u)] for u in range(w)]
        # an unused state has no edges in or out, and the states after it are unused too
        clauses += [[used(w), d(w, a, w)] for a in range(k)]
        clauses += [[used(w), -t(j, w)] for j in inner if j != w]
        if w + 1 < n - 1:
            clauses.append([used(w), -used(w + 1)])
            for u in range(w):
                clauses += [[-par(w, u), -par(w + 1, j)] for j in range(u)]  # parents ordered
                clauses += [[-par(w, u), -par(w + 1, u), -d(u, a, w), -d(u, b, w + 1)]
                            for a in range(k) for b in range(a)]  # siblings by event
    return clauses


def first_use_order(pool, x, order: list[int], n: int) -> list[list[int]]:
    """rm.lp's ``firstuse = 1``: a node of ``order`` may be in u > 1 only if an earlier one
    is in u - 1."""
    clauses = []

    def y(i: int, u: int) -> int:  # some node among order[: i + 1] is in u
        return pool.id(("y", i, u))

    for i, v in enumerate(order):
        for u in range(1, n - 1):
            clauses.append([-x(v, u), y(i, u)])
            if i:
                clauses += [[-y(i - 1, u), y(i, u)], [-y(i, u), y(i - 1, u), x(v, u)]]
            else:
                clauses.append([-y(i, u), x(v, u)])
            if u > 1:
                clauses.append([-x(v, u)] + ([y(i - 1, u - 1)] if i else []))
    return clauses


def decide(data: dict) -> dict:
    """Solve one problem (module docstring) to the end; the answer as a dict."""
    from pysat.solvers import Solver

    n, k = data["n"], data["events"]
    clauses, pool = encode(data["parent"], data["via"], set(data["accept"]), k, n,
                           data.get("symmetry", "bfs"))
    t0 = time.perf_counter()
    with Solver(name=data.get("solver", "cadical195"), bootstrap_with=clauses) as solver:
        sat = bool(solver.solve())
        seconds = time.perf_counter() - t0
        true = {lit for lit in solver.get_model() or () if lit > 0} if sat else set()
        try:
            stats = solver.accum_stats() or {}
        except NotImplementedError:  # e.g. Kissat's binding exposes no statistics
            stats = {}
    order = data.get("order", range(k))  # event number -> proposition index
    transitions = [[u, order[a], w] for u in range(n - 1) for a in range(k) for w in range(n)
                   if w != u and pool.id(("d", u, a, w)) in true]
    return {"sat": sat, "seconds": seconds, "conflicts": stats.get("conflicts"),
            "vars": pool.top, "clauses": len(clauses),
            "transitions": transitions if sat else None}


class Pending:
    """A problem being decided by :func:`decide` in a subprocess of this interpreter
    (:func:`start`); :meth:`result` waits for the answer, :meth:`close` kills the
    subprocess if it still runs."""

    def __init__(self, problem: dict) -> None:
        # the child imports this very package, wherever the parent found it
        root = str(Path(__file__).resolve().parents[2])
        env = {**os.environ, "PYTHONPATH": os.pathsep.join(
            [root] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p])}
        self.proc = subprocess.Popen([sys.executable, "-m", "deeprm.induction.sat"],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, text=True, env=env)
        try:
            self.proc.stdin.write(json.dumps(problem))
            self.proc.stdin.close()
        except BrokenPipeError:  # the child died at once: result() reports why
            pass

    def result(self, deadline: float | None = None,
               stop: Callable[[], bool] | None = None) -> dict | None:
        """The answer, or None if ``deadline`` (a ``time.perf_counter()`` value) or
        ``stop()`` comes first (the subprocess then runs on until :meth:`close`)."""
        proc = self.proc
        while proc.poll() is None:
            if (deadline is not None and time.perf_counter() >= deadline) or (
                    stop is not None and stop()):
                return None
            time.sleep(POLL)
        out, err = proc.stdout.read(), proc.stderr.read()
        if proc.returncode != 0:
            last = (err.strip().splitlines() or ["no output"])[-1]
            raise RuntimeError(f"the SAT subprocess (python -m deeprm.induction.sat) failed "
                               f"with exit code {proc.returncode}: {last}")
        return json.loads(out)

    def close(self) -> None:
        """Kill the subprocess if it still runs (idempotent)."""
        proc = self.proc
        if proc.poll() is None:
            proc.kill()
        proc.wait()
        for stream in (proc.stdin, proc.stdout, proc.stderr):
            stream.close()


def start(problem: dict) -> Pending:
    """Start deciding ``problem`` (module docstring) in a subprocess; see :class:`Pending`."""
    return Pending(problem)


def solve(problem: dict, deadline: float | None = None,
          stop: Callable[[], bool] | None = None) -> dict | None:
    """:func:`decide` in a subprocess of this interpreter; None if ``deadline`` (a
    ``time.perf_counter()`` value) or ``stop()`` comes first (the subprocess is killed)."""
    pending = start(problem)
    try:
        return pending.result(deadline, stop)
    finally:
        pending.close()


def main() -> None:
    json.dump(decide(json.load(sys.stdin)), sys.stdout)
    print()


if __name__ == "__main__":
    main()
