"""Decide "is there an RM with n states?" with a plain SAT solver (CaDiCaL, via python-sat).

    benchmarks/peers/sat-venv/bin/python benchmarks/peer_cadical.py < problem.json

An independent check of the clingo inducer's hardest calls (``benchmarks/refute.py``): the
same question as ``deeprm/induction/rm.lp`` at one state count, for prefix trees whose
labels are single events, encoded as CNF and given to a SAT solver that is not clasp. Runs
in its own venv (``benchmarks/peers/sat-venv``, made by ``refute.py``): python-sat is never
a dependency of ``deeprm``.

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
  edges), ``"first-use"`` in order of first use along the node order (value precedence).

Reads ``{"parent": [...], "via": [...], "accept": [...], "events": k, "n": n,
"symmetry": "bfs" | "first-use", "solver": name}`` (``parent[c]``, ``via[c]``: node
``c``'s parent and event index; node 0 is the root) and prints ``{"sat": bool, "seconds":
s, "conflicts": c, "vars": v, "clauses": m}``. The parent process enforces the timeout by
killing this one.
"""

from __future__ import annotations

import json
import sys
import time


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
    else:
        raise ValueError(f"symmetry must be bfs or first-use, got {symmetry!r}")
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


def main() -> None:
    from pysat.solvers import Solver

    data = json.load(sys.stdin)
    clauses, pool = encode(data["parent"], data["via"], set(data["accept"]), data["events"],
                           data["n"], data.get("symmetry", "bfs"))
    t0 = time.perf_counter()
    with Solver(name=data.get("solver", "cadical195"), bootstrap_with=clauses) as solver:
        sat = solver.solve()
        seconds = time.perf_counter() - t0
        try:
            stats = solver.accum_stats() or {}
        except NotImplementedError:  # e.g. Kissat's binding exposes no statistics
            stats = {}
    json.dump({"sat": bool(sat), "seconds": seconds, "conflicts": stats.get("conflicts"),
               "vars": pool.top, "clauses": len(clauses)}, sys.stdout)
    print()


if __name__ == "__main__":
    main()
