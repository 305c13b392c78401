"""The hand-over: a solver on *all* examples settles a state count that the inducer's
subset rounds could not (``inducer.Inducer``), and CaDiCaL's head start on it.

The solver is a back-end behind one small protocol (:class:`CountSolver`: ``usable``,
``decide``): where every label is one event, CaDiCaL on the CNF of ``induction.sat``
(:class:`CadicalCNF`, ``full_solver="cadical"``, the default), else clingo on ``rm.lp``
(:class:`ClingoASP`).

A count after a handed-over one is most likely handed over too (within one
``learn()`` call it is, at once: ``Inducer(hand_over_at_once=True)``), so its CaDiCaL starts
ahead (``Inducer(head_start=...)``; by default where the process may use two or more
CPUs): while the count before waits on its own CaDiCaL (the first core is free then), or
else with the count's subset rounds, beside them. Its answer is used only if those rounds
hand over, exactly as if it had started then, so the RM learnt is the same; if they settle
the count themselves, or LearnRM returns first, it is killed. A core that is still free
goes to the count's helper (``induction.cubes``), which only ever refutes.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import TYPE_CHECKING, Protocol

from deeprm.induction.cubes import passes_meet
from deeprm.induction.decode import clingo_rm, event_rm
from deeprm.induction.pending import Pending
from deeprm.induction.sat import event_problem, single_events
from deeprm.induction.sat import start as sat_start
from deeprm.induction.solver import Solver
from deeprm.rm import RewardMachine

if TYPE_CHECKING:
    from deeprm.induction.inducer import Inducer


def usable_cpus() -> int:
    """The CPUs this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def question(inducer: Inducer, n: int) -> dict:
    """The CNF's question (``induction.sat``) for ``n`` states on every example."""
    return {**event_problem(inducer.tree, inducer.propositions), "n": n,
            "symmetry": inducer.symmetry, "suffix_pairs": inducer.suffix_pairs,
            "shared_subtrees": inducer.shared_subtrees, "unread_stay": inducer.unread_stay,
            "degree_rungs": [list(r) for r in inducer.degree_rungs],
            "cube_events": inducer.cube_events,
            "optimise_conflicts": inducer.opt_conflicts if inducer.optimise else 0}


def start(inducer: Inducer, n: int) -> Pending:
    """CaDiCaL at work on ``n`` states, in a subprocess."""
    return sat_start(question(inducer, n))


def core_free(inducer: Inducer, n: int) -> bool:
    """Whether a core is free for count ``n``'s helper (``induction.cubes``): two or more
    CPUs, and no head start on ``n + 1`` still at work."""
    ahead = inducer.search.ahead.get(n + 1)
    return usable_cpus() > 1 and (ahead is None or ahead.done())


def head_start_due(inducer: Inducer, n: int) -> bool:
    """Whether CaDiCaL starts on count ``n`` ahead of its hand-over: where the count
    before was handed over (module docstring)."""
    return (inducer.head_start and inducer.subset and inducer.full_solver == "cadical"
            and inducer.search.handed_over == n - 1 and n <= inducer.max_states
            and single_events(inducer.tree))


def settle(inducer: Inducer, n: int, maxpos: int, all_marks: list[int],
           deadline: float | None, stop: Callable[[], bool], early: Pending | None = None
           ) -> tuple[bool | None, RewardMachine | None, bool | None]:
    """One back-end on all examples (a :class:`CountSolver` of :data:`BACKENDS`, by
    ``full_solver``; clingo where CaDiCaL's CNF cannot say it) decides ``n`` states:
    (satisfiable, or None if the
    deadline or ``stop()`` came first; its RM if satisfiable; whether that RM's edges
    are proven the fewest on all examples, or None where the solver did not minimise
    them, which clingo then does on the subset). ``early``: CaDiCaL already at work on
    this count. While it works, count ``n + 1``'s CaDiCaL starts (kept in
    ``inducer.search.ahead``) where :func:`head_start_due`; once CaDiCaL is past its degree
    rungs and a core is free (:func:`core_free`), a helper refutes this count's cubes from
    the other end (``inducer.cube_helper``: ``induction.cubes``), and the count is refuted
    where the two passes meet.

    CaDiCaL minimises the edges itself (``induction.search.fewest_edges``, within the
    inducer's ``opt_conflicts``): on all examples each bound is a few hundred
    conflicts, where clingo's optimisation on the subset often spent its whole budget
    without a model that fits every trace (docs/decisions.md)."""
    inducer.search.handed_over = n
    backend = BACKENDS[inducer.full_solver]
    if not backend.usable(inducer):
        backend = BACKENDS["clingo"]
    return backend.decide(inducer, n, maxpos, all_marks, deadline, stop, early)


Decision = tuple[bool | None, RewardMachine | None, bool | None]


class CountSolver(Protocol):
    """A back-end that decides one state count on all examples (:func:`settle`): whether
    an RM with ``n`` states fits them (None: the deadline or ``stop()`` came first), that
    RM, and whether its edges are proven the fewest (None: not minimised here)."""

    def usable(self, inducer: Inducer) -> bool: ...

    def decide(self, inducer: Inducer, n: int, maxpos: int, all_marks: list[int],
               deadline: float | None, stop: Callable[[], bool],
               early: Pending | None) -> Decision: ...


class CadicalCNF:
    """CaDiCaL on the CNF of ``induction.sat``, in a subprocess; for single-event traces.
    Starts count ``n + 1`` ahead (``search.ahead``) and, once a core is free, a helper
    refuting the cubes from the other end (``induction.cubes``)."""

    def usable(self, inducer: Inducer) -> bool:
        return single_events(inducer.tree)

    def decide(self, inducer: Inducer, n: int, maxpos: int, all_marks: list[int],
               deadline: float | None, stop: Callable[[], bool],
               early: Pending | None) -> Decision:
        del maxpos, all_marks  # the CNF reads every example from the tree
        search = inducer.search
        pending = early if early is not None else start(inducer, n)
        if head_start_due(inducer, n + 1) and n + 1 not in search.ahead:
            search.ahead[n + 1] = start(inducer, n + 1)
        helper: list[Pending] = []  # induction.cubes' backward pass, once a core is free
        refuted = [False]  # the two passes met: every cube is refuted

        search.work = {**search.work, "cadical": (pending,)}  # Inducer.progress()

        def poll() -> bool:
            if (not helper and inducer.cube_helper and "refuted_below" in pending.progress
                    and core_free(inducer, n)):  # past its degree rungs, and a core is free
                helper.append(sat_start({**question(inducer, n), "helper": True}))
                search.work = {**search.work, "cadical": (pending, helper[0])}
            refuted[0] = bool(helper) and passes_meet(pending.progress, helper[0].progress)
            return refuted[0]

        try:
            answer = pending.result(deadline, lambda: stop() or poll())
        finally:
            pending.close()
            for h in helper:
                h.close()
            search.work = {k: v for k, v in search.work.items() if k != "cadical"}
        if answer is None:
            if refuted[0]:
                search.refuted_by_cubes = n
                return False, None, None
            return None, None, None
        if not answer["sat"]:
            return False, None, None
        rm = event_rm(answer["transitions"], n, inducer.propositions)
        return True, rm, answer.get("optimal")


class ClingoASP:
    """clingo on ``rm.lp`` with every example grounded; for any traces."""

    def usable(self, inducer: Inducer) -> bool:
        return True

    def decide(self, inducer: Inducer, n: int, maxpos: int, all_marks: list[int],
               deadline: float | None, stop: Callable[[], bool],
               early: Pending | None) -> Decision:
        del early  # clingo does not start ahead
        full = Solver(inducer, n, maxpos=maxpos)
        full.ground(all_marks)
        sat, model, _ = full.solve(deadline, False, None, stop)
        return sat, (clingo_rm(model, n, inducer.propositions)[0] if sat else None), None


# the hand-over's back-ends, by ``InducerOptions.full_solver``
BACKENDS: dict[str, CountSolver] = {"cadical": CadicalCNF(), "clingo": ClingoASP()}
