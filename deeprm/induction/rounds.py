"""One state count of LearnRM (``inducer.Inducer``): counterexample-guided rounds on the
subset solver, and the hand-over to a solver on all examples (``handover``) when a round
uses up its slice of conflicts, or at once where the count before was handed over in the
same ``learn()`` call (:func:`hand_over_now`)."""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

from deeprm.induction.decode import clingo_rm
from deeprm.induction.pending import Pending
from deeprm.induction.result import CallStats
from deeprm.induction.simplify import simplify
from deeprm.induction.solver import Prover, Solver
from deeprm.rm import RewardMachine

if TYPE_CHECKING:
    from deeprm.induction.inducer import Inducer


def search(inducer: Inducer, n: int, t0: float, deadline: float | None, sub: Solver,
           all_marks: list[int], prover: list[Prover], early: Pending | None
           ) -> tuple[CallStats, RewardMachine | None, int]:
    """Settle count ``n`` on the subset solver ``sub`` (``t0``: when the count began;
    ``prover``: the prover, once started; ``early``: CaDiCaL's head start on it):
    (the call's stats, the RM if satisfiable, the examples it violates)."""
    # Counterexample-guided rounds on the subset solver, searching for any model first
    # (no optimisation), each round within `slice` conflicts. Near the hardness
    # threshold the subset can stay satisfiable for many rounds; once a round uses up
    # its slice, a solver on all examples takes the state count over and settles it
    # (docs/decisions.md: that beat alternating the two in doubling slices). A
    # conflict budget (not a time budget) keeps the outcome deterministic. Once a model fits every
    # trace, optimise on the subset and check the optimum again. From the first
    # slice on, the prover (``solver.Prover``) may end the count as UNSAT early.
    rounds, optimising, batch = 0, inducer.noise > 0, inducer.batch
    subset_rounds, handed_over = 0, False
    slice_ = inducer.slice_conflicts if inducer.subset else None
    fitting: RewardMachine | None = None  # the first model that fits every trace

    def refuted() -> bool:
        return bool(prover) and prover[0].unsat

    while True:
        rounds += 1
        if rounds == 1 and hand_over_now(inducer, n):
            sat, model, finished, handing_over = None, None, False, True
        else:
            limit = inducer.opt_conflicts if optimising and inducer.optimise else slice_
            subset_rounds += 1
            sat, model, finished = sub.solve(deadline, optimising and inducer.optimise,
                                             limit, refuted if prover else None)
            handing_over = (sat is None and not optimising and slice_ is not None
                            and not sub.timed_out and not refuted())
        rm = None  # an RM the hand-over found
        if handing_over:
            # the subset solver used up its slice (or the count before was handed
            # over: hand_over_now): a solver on all examples settles the count
            # (unless the deadline or the prover comes first)
            handed_over = True
            if inducer.prover:
                prover.append(Prover(inducer, n, sub.maxpos, inducer.prover))
            fsat, rm, fewest = inducer._settle(n, sub.maxpos, all_marks, deadline, refuted,
                                            early)
            if fsat is not None:
                sat, finished = fsat, True
            if fewest is not None:  # CaDiCaL minimised the edges on all examples
                optimising, finished = True, fewest
        stats = dict(rounds=rounds, solver_nodes=len(sub.nodes),
                     tree_nodes=inducer.tree.n_nodes, optimal=finished,
                     head_start=early is not None and inducer.search.handed_over == n,
                     helped=inducer.search.refuted_by_cubes == n,
                     handed_over=handed_over, subset_rounds=subset_rounds)
        if refuted() and not sat:  # the prover proved it: no RM with n states
            stats.update(optimal=True, refuted_by_prover=True)
            return CallStats(n, False, time.perf_counter() - t0, **stats), None, 0
        if sat is None and fitting is not None:  # out of time while optimising
            sat, model = True, None
            stats["optimal"] = False
        if not sat:
            return CallStats(n, sat, time.perf_counter() - t0, **stats), None, 0
        if rm is not None:
            violated = 0
        else:
            rm, violated = (clingo_rm(model, n, inducer.propositions) if model is not None
                             else (fitting, 0))
        wrong = [] if inducer.noise else inducer.tree.misclassified(rm)
        if not wrong and (optimising or not inducer.optimise):
            if not inducer.noise:
                rm = simplify(rm, inducer.tree)
            return CallStats(n, True, time.perf_counter() - t0, **stats), rm, violated
        if not wrong:
            fitting, optimising = rm, True
            continue
        sub.ground(wrong[:batch])
        batch *= 2


def hand_over_now(inducer: Inducer, n: int) -> bool:
    """Whether count ``n`` goes to the solver on all examples without subset rounds:
    the count before was handed over in this ``learn()`` call (``hand_over_at_once``).
    Such a count is most likely handed over too, and CaDiCaL's head start on it
    (``handover``) is then used at once; the rule does not depend on timing, so the
    RM learnt is still the same with or without the head start."""
    return (inducer.hand_over_at_once and inducer.subset and inducer.search.handed_over == n - 1
            and n - 1 >= inducer.search.first)
