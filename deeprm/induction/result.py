"""What LearnRM reports: the work per state count tried, the outcome of a call, and the
lines that say so on a terminal (:func:`count_line`, :func:`progress_line`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from deeprm.rm import RewardMachine

if TYPE_CHECKING:
    from deeprm.induction.pending import Pending


@dataclass(frozen=True)
class CallStats:
    """The work at one state count: outcome (None: timed out), seconds, solver rounds,
    the examples (tree nodes) the solver saw out of all, whether the optimum was proven,
    whether the prover (``solver.Prover``) was first to prove it unsatisfiable, whether
    it was decided without a solver (``two_state``), whether it was handed over to a
    solver on all examples, and how many of its rounds solved on the subset."""

    n_states: int
    sat: bool | None
    seconds: float
    rounds: int
    solver_nodes: int
    tree_nodes: int
    optimal: bool = True
    refuted_by_prover: bool = False
    direct: bool = False  # decided without clingo (two states: induction.two_state)
    head_start: bool = False  # the hand-over's CaDiCaL ran beside the subset rounds
    helped: bool = False  # refuted where CaDiCaL's cubes met its helper's (induction.cubes)
    handed_over: bool = False  # settled (or tried) by a solver on all examples (handover)
    subset_rounds: int = 0  # clingo solves on the subset of the examples


@dataclass
class SearchState:
    """What a ``learn()`` call knows about its state counts, beyond the examples: the count
    it started at, the last count a solver on all examples settled (handed over), CaDiCaL
    searches started ahead on the next count (by count), the last count refuted where
    CaDiCaL's cubes met its helper's, and the count at work now (for ``progress()``:
    replaced whole, never changed in place, so another thread may read it)."""

    first: int = 2
    handed_over: int = 0
    ahead: dict[int, Pending] = field(default_factory=dict)
    refuted_by_cubes: int = 0
    work: dict = field(default_factory=dict)


@dataclass
class InductionResult:
    """A LearnRM call's outcome. ``proven_minimal`` is False for an anytime answer: an RM
    with more states that fits every example, found after proving that ``unproven``
    states cannot work ran out of time (the next call tries that count again)."""

    rm: RewardMachine | None
    status: str  # "ok" | "timeout" | "max_states"
    calls: list[CallStats] = field(default_factory=list)
    tree_nodes: int = 0
    violated: int = 0  # example traces given up on (noise mode)
    proven_minimal: bool = True
    unproven: int | None = None  # the state count whose proof ran out of time

    @property
    def seconds(self) -> float:
        return sum(c.seconds for c in self.calls)

    @property
    def message(self) -> str:
        last = self.calls[-1] if self.calls else None
        if self.status == "ok" and not self.proven_minimal:
            return (f"learnt an RM with {self.rm.n_states} states in {self.seconds:.2f} s, "
                    f"not proven minimal ({self.unproven} states ran out of time)")
        if self.status == "ok":
            return f"learnt an RM with {self.rm.n_states} states in {self.seconds:.2f} s"
        if self.status == "timeout" and last is not None:
            return f"no RM found within {last.seconds:.1f} s at {last.n_states} states"
        return f"no RM with at most {last.n_states if last else '?'} states fits the traces"


OUTCOMES = {True: "sat", False: "unsat", None: "timeout"}  # a count's outcome, by CallStats.sat


def count_line(c: CallStats) -> str:
    """One settled state count as the CLI prints it: outcome, seconds and how."""
    outcome = OUTCOMES[c.sat]
    how = ("decided without clingo" if c.direct else
           f"{c.rounds} round{'' if c.rounds == 1 else 's'}, "
           f"{c.solver_nodes}/{c.tree_nodes} tree nodes in the solver")
    if c.helped:
        how += "; refuted where CaDiCaL's cubes met its helper's"
    return f"  {c.n_states} states: {outcome:<7} {c.seconds:8.3f} s  ({how})"


def progress_line(p: dict) -> str:
    """A state count still at work (``Inducer.progress()``) as one line; "" for none."""
    if not p:
        return ""
    line = f"  {p['states']} states: working, {p['seconds']:.0f} s so far"
    if not p.get("cadical"):
        return line
    if "refuted_below" not in p:
        bound = p.get("bound")
        return line + (" (CaDiCaL on all examples)" if bound is None else
                       f" (CaDiCaL on all examples, every state moving on at most {bound} "
                       f"events)")
    line += f" (CaDiCaL on all examples: {p['refuted_below']:,} of {p['cubes']:,} cubes refuted"
    if "refuted_from" in p:
        line += f", {p['cubes'] - p['refuted_from']:,} more from the other end"
    return line + ")"
