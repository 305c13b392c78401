"""LearnRM (paper, Algorithm 1) on clingo: the RM with the fewest states consistent with
goal and incomplete traces.

``Inducer.learn()`` starts at the current number of states (initially 2: u0 and uA) and
adds one state at a time until the encoding (``rm.lp``) is satisfiable, so the result is
minimal. At each state count the solver works on a *subset* of the examples that grows by
counterexamples (``subset=True``): a subset is a relaxation, so "unsatisfiable" on it is
final, and a model is accepted only once it classifies every trace correctly; otherwise the
shortest misclassified traces join the subset and the solver continues. Near the hardness
threshold the subset can stay satisfiable for many rounds: a round that needs more than
``slice_conflicts`` conflicts hands the state count over to a solver on all examples, which
settles it: CaDiCaL on a CNF of the question where every label is one event
(``full_solver="cadical"``, the default: ``induction.sat``), else clingo. The subset lives
in one clingo ``Control`` per state count and grows by multi-shot grounding
(``incremental``): only new tree nodes are grounded and the solver keeps what it has
learnt, also across calls as Algorithm 1 adds traces. Among minimal-state RMs clingo
returns one with the fewest edges, then the fewest literals, on the subset (``optimise``);
where CaDiCaL found the count's model, CaDiCaL itself minimises the edges, on all examples
(``induction.search.fewest_edges``), and clingo does not optimise again. Both within
``opt_conflicts`` conflicts: a model not proven to have the fewest edges is still returned.

The CNF has its suffix-pair clauses (``induction.sat``; ``suffix_pairs=False``: without
them, docs/decisions.md) and one set of variables for the tree nodes with
equal subtrees (``shared_subtrees``: ``induction.cnf.subtree_classes``), and it makes
every transition that no example reads a stay (``unread_stay``:
``induction.cnf.unread_stays``); CaDiCaL searches
it first under bounds on the events each state moves on (``degree_rungs``:
``induction.search.solve_by_degree``; ``()``: without); the answer is the CNF's own either
way, so the state count stays minimal.

Where the count before was handed over, CaDiCaL starts on the next count ahead of its
hand-over (``head_start``: ``handover``); the RM learnt is the same. Such a count is
handed over at once, without subset rounds of its own, where the count before was handed
over in the same ``learn()`` call (``hand_over_at_once``, the default: most such counts
are handed over anyway, and the head start's answer is then used as it comes). CaDiCaL's search
without a bound goes through cubes of u0's transitions (``cube_events``; 0: one search),
and where a core is free a second CaDiCaL refutes them from the other end
(``cube_helper``: ``induction.cubes``); its models are never used, so the RM learnt is
the same with or without it. ``learn(budget=...)`` bounds a whole call, all state counts
together.

With ``prover="trendy"`` (off by default: docs/decisions.md), when a state
count is not settled within the first slice of conflicts, a second solver (another clasp
configuration on all examples, :class:`~deeprm.induction.solver.Prover`) starts on its own
thread and may prove the count unsatisfiable first; it never
supplies a model, so wherever LearnRM finishes without it, it learns the same RM with it.

At two states the answer is often certain without a solver (``two_state``: no formula
fits, or exactly one smallest formula does); those calls skip clingo, whose start-up would
dominate them, and learn the same RM (``direct=False`` turns this off).

``symmetry`` picks the encoding's symmetry breaking (``rm.lp``): ``"bfs"`` (the default)
numbers the states in breadth-first order of the RM, ``"first-use"`` in the order the tree
nodes first enter them; measured in docs/decisions.md, neither wins everywhere.

Each call has a timeout per state count. When a count n runs out of time, ``anytime``
(the default) goes on to the next counts, each within the timeout, until one is
satisfiable: its RM fits every example but is not proven minimal (``proven_minimal=False``,
``unproven=n``), and the inducer stays at n, so its next call tries to settle n again.
Without such an RM the result says ``status="timeout"`` and carries no RM, never a wrong
one. Solver settings are deterministic: the same traces give the same RM (given the same
timeouts).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any

from deeprm.induction import handover, rounds
from deeprm.induction.options import InducerOptions
from deeprm.induction.pending import Pending
from deeprm.induction.result import CallStats, InductionResult, SearchState
from deeprm.induction.solver import Prover, Solver
from deeprm.induction.traces import TraceError, TraceSet, _order, strip_empty
from deeprm.induction.tree import PrefixTree
from deeprm.induction.two_state import two_state
from deeprm.rm import RewardMachine


class Inducer:
    """Stateful LearnRM for one agent: keeps the examples, state count and solver."""

    def __init__(self, propositions: Sequence[str], options: InducerOptions | None = None,
                 **settings: Any) -> None:
        """``options`` (or the same fields as keywords, ``Inducer(props, timeout=5)``), all
        checked at once on construction (:class:`~deeprm.induction.options.InducerOptions`)."""
        if options is not None and settings:
            raise ValueError("give either options= or keyword settings, not both")
        self.options = opts = options or InducerOptions(**settings)
        self.propositions = tuple(propositions)
        if not self.propositions or len(set(self.propositions)) != len(self.propositions):
            raise ValueError(f"propositions must be distinct and non-empty: {propositions}")
        self._prop = {p: i for i, p in enumerate(self.propositions)}
        self.max_states, self.timeout, self.noise = opts.max_states, opts.timeout, opts.noise
        # the noise budget is one sum over all examples: one batch, all examples
        self.incremental = opts.incremental and opts.noise == 0
        self.subset = opts.subset and opts.noise == 0
        self.optimise, self.batch = opts.optimise, opts.batch
        self.configuration = opts.configuration
        # a second solver thread that may refute a hard state count early (solver.Prover):
        # its clasp configuration, or None for none
        self.prover = opts.prover if self.subset else None
        self.opt_conflicts, self.slice_conflicts = opts.opt_conflicts, opts.slice_conflicts
        # two states are decided in Python where the answer is certain (two_state)
        self.direct = opts.direct and opts.noise == 0
        self.symmetry = opts.symmetry
        self.full_solver = opts.full_solver  # who settles a hard state count (single events)
        self.suffix_pairs = opts.suffix_pairs  # the CNF's suffix-pair clauses (induction.sat)
        # tree nodes with equal subtrees share the CNF's variables (cnf.subtree_classes)
        self.shared_subtrees = opts.shared_subtrees
        # an event no tree node in u reads leaves u where it is (cnf.unread_stays)
        self.unread_stay = opts.unread_stay
        # CaDiCaL's search under out-degree bounds first (search.solve_by_degree)
        self.degree_rungs = opts.degree_rungs
        # CaDiCaL ahead of a hand-over (handover.start); by default where 2+ CPUs are ours
        cpus = handover.usable_cpus()
        self.head_start = cpus > 1 if opts.head_start is None else opts.head_start
        # CaDiCaL's search without a bound in cubes (induction.cubes), and a second CaDiCaL
        # refuting them from the other end where a core is free; by default where 2+ CPUs
        self.cube_events = opts.cube_events
        self.cube_helper = (cpus > 1 if opts.cube_helper is None
                            else opts.cube_helper) and opts.cube_events > 0
        # a count after one handed over in the same learn() call skips the subset rounds
        self.hand_over_at_once = opts.hand_over_at_once
        self.n_states = 2
        self.tree = PrefixTree()
        self._goal: set = set()
        self._incomplete: set = set()
        self._sub: Solver | None = None
        self.search = SearchState()  # what this learn() call knows of its state counts

    # -- examples ------------------------------------------------------------------------
    def add(self, traces: TraceSet) -> int:
        """Insert traces not seen before into the prefix tree; returns how many were new."""
        unknown = set(traces.observed) - set(self.propositions)
        if unknown:
            raise TraceError(f"traces use propositions {', '.join(sorted(unknown))} outside "
                             f"the inducer's set {' '.join(self.propositions)}")
        new = 0
        for kind, traces_, seen in (("accept", traces.goal, self._goal),
                                    ("reject", traces.incomplete, self._incomplete)):
            for t in sorted({strip_empty(t) for t in traces_} - seen, key=_order):
                seen.add(t)
                new += 1
                self._mark(self.tree.insert(t), kind)
        return new

    def _mark(self, node: int, kind: str) -> None:
        t = self.tree
        other = t.reject if kind == "accept" else t.accept
        contradiction = node in other or (
            t.marked_above(node, t.accept) if kind == "reject" else t.marked_below(node, t.reject))
        if contradiction and self.noise == 0:
            raise TraceError("contradicting examples: a trace is both a goal trace and an "
                             "incomplete one (or an incomplete trace extends a goal trace); "
                             "use noise > 0 to tolerate mislabelled traces")
        getattr(t, kind).add(node)
        t.weight[node, kind] = t.weight.get((node, kind), 0) + 1

    # -- solving -------------------------------------------------------------------------
    def _learn_at(self, n: int, until: float | None = None
                  ) -> tuple[CallStats, RewardMachine | None, int]:
        t0 = time.perf_counter()
        self.search.work = {"states": n, "since": t0}
        if n == 2 and self.direct:
            decided = two_state(self.tree, self.propositions)
            if decided is not None:
                sat, rm = decided
                return CallStats(2, sat, time.perf_counter() - t0, rounds=0, solver_nodes=0,
                                 tree_nodes=self.tree.n_nodes, direct=True), rm, 0
        deadline = None if self.timeout is None else t0 + self.timeout
        if until is not None:  # learn()'s budget for all counts
            deadline = until if deadline is None else min(deadline, until)
        biggest = max((len(lab) for lab in self.tree.labels), default=1)
        sub = self._sub
        if sub is None or sub.n != n or not self.incremental or biggest > sub.maxpos:
            sub = self._sub = Solver(self, n)  # a larger label relaxes the encoding
        all_marks = self.tree.examples()
        if not self.subset:
            sub.ground(all_marks)
        elif not sub.marks:
            sub.ground(all_marks[: self.batch])
        prover: list[Prover] = []  # started when the subset solver first needs help
        early = self.search.ahead.pop(n, None)  # started while count n - 1 was handed over
        if early is None and self._head_start(n):
            early = handover.start(self, n)
        try:
            return rounds.search(self, n, t0, deadline, sub, all_marks, prover, early)
        finally:
            for p in prover:
                p.close()
            if early is not None:
                early.close()

    def _head_start(self, n: int) -> bool:
        """Whether CaDiCaL starts on count ``n`` ahead of its hand-over (``handover``)."""
        return handover.head_start_due(self, n)

    def learn(self, traces: TraceSet | None = None, budget: float | None = None,
              on_count: Callable[[CallStats], None] | None = None) -> InductionResult:
        """LearnRM: the minimal RM for every trace added so far (plus ``traces``);
        ``budget``: seconds for the whole call, all state counts together (``timeout``
        bounds each count); ``on_count(stats)`` as each state count is settled or runs
        out of time, with the stats that end up in the result's ``calls``."""
        if budget is not None and budget <= 0:
            raise ValueError(f"budget must be positive, got {budget}")
        until = None if budget is None else time.perf_counter() + budget
        if traces is not None:
            self.add(traces)
        self.search.first = self.n_states
        calls: list[CallStats] = []
        try:
            while True:
                stats, rm, violated = self._learn_at(self.n_states, until)
                calls.append(stats)
                if on_count is not None:
                    on_count(stats)
                if stats.sat is None:
                    return self._anytime(calls, until, on_count)
                if stats.sat:
                    return InductionResult(rm, "ok", calls, self.tree.n_nodes, violated)
                if self.n_states >= self.max_states:
                    return InductionResult(None, "max_states", calls, self.tree.n_nodes)
                self.n_states += 1
        finally:  # a count started ahead is of no use once the call returns
            for pending in self.search.ahead.values():
                pending.close()
            self.search.ahead.clear()
            self.search.work = {}

    def _anytime(self, calls: list[CallStats], until: float | None,
                 on_count: Callable[[CallStats], None] | None) -> InductionResult:
        """After count n ran out of time: with ``anytime``, the next counts in turn (each
        within ``timeout``; CaDiCaL may have started on n + 1 ahead of time) until one is
        satisfiable, whose RM fits every example but is not proven minimal, or one runs
        out of time too (then no RM). ``n_states`` stays n, so the next call tries n
        again."""
        n = self.n_states
        done = InductionResult(None, "timeout", calls, self.tree.n_nodes)
        if not self.options.anytime:
            return done
        for k in range(n + 1, self.max_states + 1):
            if until is not None and time.perf_counter() >= until:
                return done
            stats, rm, violated = self._learn_at(k, until)
            calls.append(stats)
            if on_count is not None:
                on_count(stats)
            if stats.sat is None:
                return done
            if stats.sat:
                return InductionResult(rm, "ok", calls, self.tree.n_nodes, violated,
                                       proven_minimal=False, unproven=n)
        return done

    def progress(self) -> dict:
        """Where the current ``learn()`` call is, for progress lines (another thread may
        ask while it runs): ``{}`` outside a call, else ``{"states": n, "seconds": s}``
        (the state count at work and its seconds so far), and while CaDiCaL settles it
        on all examples (``handover``) also ``"cadical": True``, ``"bound"`` (the
        out-degree bound of the rung it is on, ``search.solve_by_degree``; None past them)
        and the cubes' reports (``induction.cubes``): ``"cubes"`` (their number) and
        ``"refuted_below"`` once it walks them, ``"refuted_from"`` once the helper has
        refuted some."""
        work = self.search.work
        if not work:
            return {}
        out = {"states": work["states"], "seconds": time.perf_counter() - work["since"]}
        for pending in work.get("cadical", ()):  # the count's CaDiCaL, then its helper
            out.update(pending.progress, cadical=True)
        return out

    def _settle(self, n: int, maxpos: int, all_marks: list[int], deadline: float | None,
                stop: Callable[[], bool], early: Pending | None = None
                ) -> tuple[bool | None, RewardMachine | None, bool | None]:
        """The hand-over of count ``n`` (``handover.settle``)."""
        return handover.settle(self, n, maxpos, all_marks, deadline, stop, early)


def learn_rm(
    traces: TraceSet,
    *,
    propositions: Sequence[str] | None = None,
    start_states: int = 2,
    **kwargs,
) -> InductionResult:
    """One-shot LearnRM over ``traces`` (keyword arguments as :class:`Inducer`)."""
    props = tuple(propositions) if propositions is not None else traces.observed
    inducer = Inducer(props, **kwargs)
    inducer.n_states = max(2, start_states)
    return inducer.learn(traces)
