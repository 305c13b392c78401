"""CaDiCaL's searches of ``induction.cnf``'s CNF: under out-degree bounds first
(:func:`solve_by_degree`), and, from a model, for the fewest edges (:func:`fewest_edges`)."""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

from pysat.card import ITotalizer

from deeprm.induction.cubes import CubeTree, forward

if TYPE_CHECKING:
    from pysat.formula import IDPool
    from pysat.solvers import Solver

# solve_by_degree's default rungs: (at most K moving events per state, conflicts)
DEGREE_RUNGS = ((2, 10_000), (3, 50_000), (4, 50_000))


def solve_by_degree(solver: Solver, pool: IDPool, n: int, k: int, rungs: list[tuple[int, int]],
                    cubes: CubeTree | None = None,
                    progress: Callable[[dict], None] | None = None
                    ) -> tuple[bool, int | None]:
    """Solve the CNF in ``solver`` (python-sat), first under "every state moves on at most
    ``K`` events" for each ``(K, conflicts)`` of ``rungs`` (assumptions on totalizers,
    within that many conflicts each), then without a bound. Returns whether the CNF is
    satisfiable and the bound its model was found under (None: none).

    Any model is a model of the CNF (a bound only narrows the search), and
    "unsatisfiable" under a bound counts only when the bound's assumptions are not in its
    core, so the answer is the CNF's own: minimality is untouched. Random RMs move on few
    of their events in each state (1-3 of 6-10), so a small bound finds models that the
    unbounded search does not reach soon (docs/decisions.md). Deterministic: the rungs are
    conflict budgets.

    ``cubes`` (``induction.cubes.CubeTree``): the search without a bound goes through
    them in order (``induction.cubes.forward``, reporting to ``progress``), so that a
    helper can refute them from the other end. ``progress({"bound": K})`` as each rung
    starts, ``{"bound": None}`` once they are past."""
    if rungs:
        top = max(bound for bound, _ in rungs)
        totals = []
        for u in range(n - 1):
            moves = [-pool.id(("d", u, a, u)) for a in range(k)]  # u moves on a
            total = ITotalizer(lits=moves, ubound=top, top_id=pool.top)
            pool.top = total.top_id
            solver.append_formula(total.cnf.clauses)
            totals.append(total)
        for bound, conflicts in rungs:
            if bound >= k:
                break
            if progress is not None:
                progress({"bound": bound})
            solver.conf_budget(conflicts)
            assumptions = [-t.rhs[bound] for t in totals if bound < len(t.rhs)]
            answer = solver.solve_limited(assumptions=assumptions)
            if answer:
                return True, bound
            if answer is False and not solver.get_core():
                return False, None  # unsatisfiable whatever the bound
        if progress is not None:
            progress({"bound": None})
    if cubes is not None:
        return forward(solver, cubes, progress), None
    return bool(solver.solve()), None


def fewest_edges(solver: Solver, pool: IDPool, n: int, k: int, true: set[int], conflicts: int,
                 better: Callable[[set[int]], None] | None = None
                 ) -> tuple[set[int], bool, int]:
    """From a model of ``induction.cnf.encode``'s CNF in ``solver`` (a python-sat solver;
    ``true``: the model's true variables), models with fewer and fewer edges, each bound
    one below the last model's count, within ``conflicts`` conflicts in all (a conflict
    budget, so the result is deterministic). Returns the last model's true variables,
    whether its edge count is proven the fewest (the next bound unsatisfiable), and the
    conflicts spent; ``better(true)`` hears of each improvement."""
    edges = [-pool.id(("d", u, a, u)) for u in range(n - 1) for a in range(k)]  # u moves on a

    def count(model: set[int]) -> int:
        return sum(1 for lit in edges if -lit not in model)

    best = count(true)
    if best == 0:
        return true, True, 0
    total = ITotalizer(lits=edges, ubound=best, top_id=pool.top)  # rhs[i]: over i edges
    solver.append_formula(total.cnf.clauses)
    start = spent = solver.accum_stats()["conflicts"]
    while best > 0 and spent - start < conflicts:
        solver.conf_budget(conflicts - (spent - start))
        answer = solver.solve_limited(assumptions=[-total.rhs[best - 1]])
        spent = solver.accum_stats()["conflicts"]
        if answer is None:  # out of conflicts
            break
        if answer is False:
            return true, True, spent - start
        true = {lit for lit in solver.get_model() if lit > 0}
        best = count(true)
        if better is not None:
            better(true)
    return true, best == 0, spent - start
