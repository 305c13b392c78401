"""A state count's search split into cubes over u0's transitions, so that a second CaDiCaL
(the helper) can refute cubes from the other end while the count's own CaDiCaL works
forwards (cube and conquer, two-ended).

Under the breadth-first order of ``induction.cnf.bfs_order`` every state that u0 moves to
has u0 as its parent, and u0's children are numbered in the order of their events. So on
each event, in event order, u0 stays, enters uA, or moves to the next state it has not
reached yet (uA on one event at most): u0's targets on its first ``events`` events (its
row) take fewer than ``3 ** events`` values, and these cubes (assumptions on the ``d``
variables) cover every model of the CNF exactly once. They are the leaves of a tree
(:class:`CubeTree`) whose nodes are the rows' beginnings, numbered left to right, so a
subtree is a range of cube numbers.

* :func:`forward`: the count's own CaDiCaL (``induction.sat``), after its degree rungs,
  walks the tree depth first: a beginning gets ``PRUNE_CONFLICTS`` conflicts, a whole row
  as many as it needs, and where CaDiCaL refutes one, the beginning its core names
  (its assumptions up to the last one in the core) is refuted with its whole subtree.
  Its first model is the answer; after each subtree refuted it reports ``refuted_below``
  (every cube before that number is refuted). It does so whether or not a helper runs, so
  the RM learnt is the same.
* :func:`backward`: the helper, a second CaDiCaL on the same CNF (no rungs), walks the
  tree from the right and reports ``refuted_from`` (every cube from that number on is
  refuted); a model it finds is never used (``sat_at``: its cube, and it stops there).
* :func:`met`: the count has no RM once the two reports meet.

Whole rows beat short beginnings even on one core: rand-10-s1's 9 states (no RM) took
289,179 conflicts in rows of its 9 events against 420,789 in one search
(docs/decisions.md). Where a second core is free while a count's CaDiCaL works
(``handover.settle``: none while the next count's head start runs), the helper runs
beside it."""

from __future__ import annotations

from collections.abc import Callable
from functools import lru_cache
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from pysat.formula import IDPool
    from pysat.solvers import Solver

CUBE_EVENTS = 12  # u0's first events whose targets split a count's search (its whole row
# in every case of benchmarks/induction.py: 6-10 events)
PRUNE_CONFLICTS = 10  # what a row's beginning gets before it is split


class CubeTree:
    """u0's rows (targets on its first ``events`` events) as a tree of their beginnings,
    for ``n`` states and ``k`` events; ``pool``: the CNF's variable pool (``d`` variables).
    A beginning is ``(a, new, entered)``: ``a`` events decided, ``new`` the next state not
    reached yet, ``entered`` whether u0 enters uA on one of them."""

    def __init__(self, pool: IDPool, n: int, k: int, events: int = CUBE_EVENTS) -> None:
        self.pool, self.final, self.depth = pool, n - 1, min(events, k)
        self.count = lru_cache(maxsize=None)(self._count)
        self.total = self.count(0, 1, False)

    def lit(self, a: int, w: int) -> int:
        """``d(u0, a, w)``: event ``a`` takes u0 to ``w``."""
        return self.pool.id(("d", 0, a, w))

    def options(self, a: int, new: int, entered: bool) -> list[tuple[int, int, bool]]:
        """u0's targets on event ``a`` in order (stay, uA, the next new state), each with
        the beginning after it: ``(w, new, entered)``."""
        out = [(0, new, entered)]
        if not entered:
            out.append((self.final, new, True))
        if new < self.final:
            out.append((new, new + 1, entered))
        return out

    def _count(self, a: int, new: int, entered: bool) -> int:
        """How many rows begin so."""
        if a == self.depth:
            return 1
        return sum(self.count(a + 1, nw, en) for _, nw, en in self.options(a, new, entered))

    def cubes(self) -> list[list[int]]:
        """Every row as a cube, in order (cube number = list index)."""
        out: list[list[int]] = []

        def extend(a: int, new: int, entered: bool, cube: list[int]) -> None:
            if a == self.depth:
                out.append(cube)
                return
            for w, nw, en in self.options(a, new, entered):
                extend(a + 1, nw, en, cube + [self.lit(a, w)])

        extend(0, 1, False, [])
        return out

    def number(self, true: set[int]) -> int:
        """The number of the cube that a model (``true``: its true variables) lies in."""
        lo, new, entered = 0, 1, False
        for a in range(self.depth):
            for w, nw, en in self.options(a, new, entered):
                if self.lit(a, w) in true:
                    new, entered = nw, en
                    break
                lo += self.count(a + 1, nw, en)
        return lo


def _walk(solver: Solver, tree: CubeTree, reverse: bool,
          refuted: Callable[[int, int], None]) -> bool:
    """Depth first through ``tree`` (from the right with ``reverse``); ``refuted(lo, hi)``
    after each subtree refuted (its cubes ``lo .. hi - 1``). True at a model (left in the
    solver), False once every cube is refuted."""

    def visit(a: int, new: int, entered: bool, cube: list[int], lo: int) -> bool | int:
        # True: a model; j: the beginning of the first j assumptions is refuted
        if a == tree.depth:
            answer = solver.solve(assumptions=cube)
        else:
            solver.conf_budget(PRUNE_CONFLICTS)
            answer = solver.solve_limited(assumptions=cube)
        if answer:
            return True
        if answer is False:
            core = set(solver.get_core() or ())
            return max((i + 1 for i, lit in enumerate(cube) if lit in core), default=0)
        children, start = [], lo
        for w, nw, en in tree.options(a, new, entered):
            children.append((tree.lit(a, w), nw, en, start))
            start += tree.count(a + 1, nw, en)
        for lit, nw, en, child_lo in (reversed(children) if reverse else children):
            got = visit(a + 1, nw, en, cube + [lit], child_lo)
            if got is True:
                return True
            if got <= a:  # a beginning above this one is refuted
                return got
            refuted(child_lo, child_lo + tree.count(a + 1, nw, en))
        return a

    if visit(0, 1, False, [], 0) is True:
        return True
    refuted(0, tree.total)
    return False


def forward(solver: Solver, tree: CubeTree, progress: Callable[[dict], None] | None = None) -> bool:
    """Walk ``tree`` left to right in ``solver`` (python-sat; module docstring); True at the
    first model (left in the solver), False once every cube is refuted.
    ``progress({"refuted_below": i})`` as it starts (``i = 0``, with ``"cubes"``: their
    number) and after each subtree refuted."""
    report = progress or (lambda what: None)
    report({"refuted_below": 0, "cubes": tree.total})
    return _walk(solver, tree, False, lambda lo, hi: report({"refuted_below": hi}))


def backward(solver: Solver, tree: CubeTree, progress: Callable[[dict], None] | None = None
             ) -> int | None:
    """Walk ``tree`` from the right in ``solver``; returns the number of the cube of the
    first model found, or None once every cube is refuted. ``progress({"refuted_from":
    j})`` after each subtree refuted, ``{"sat_at": i}`` at a model."""
    report = progress or (lambda what: None)
    if not _walk(solver, tree, True, lambda lo, hi: report({"refuted_from": lo})):
        return None
    at = tree.number({lit for lit in solver.get_model() if lit > 0})
    report({"sat_at": at})
    return at


def passes_meet(forward_report: dict | None, backward_report: dict | None) -> bool:
    """Whether the two passes' latest reports (:func:`forward`'s, :func:`backward`'s)
    have refuted every cube between them."""
    if backward_report is None or "refuted_from" not in backward_report:
        return False
    below = (forward_report or {}).get("refuted_below", 0)
    return below >= backward_report["refuted_from"]
