"""The clingo side of LearnRM: one solver at ``n`` states over a growing set of examples,
and the prover, a second solver that runs beside LearnRM's own on another thread.

:class:`Solver` grounds ``rm.lp``'s ``base`` once and each batch of prefix-tree nodes as
``examples(k)`` (multi-shot), and solves under a deadline and a conflict budget.

:class:`Prover` solves the same state count on *all* examples with another clasp
configuration, on its own thread (clingo releases the GIL while it searches), and can only
end the state count early by proving it unsatisfiable. Its models are never used, so the
learnt RM is what LearnRM's own deterministic search gives; only the time to refute a
state count changes. Measured (docs/decisions.md): it refutes some hard counts sooner,
but the two solvers share the cores, so elsewhere it costs; hence
``Inducer(prover=None)`` by default.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from importlib import resources
from typing import TYPE_CHECKING

import clingo

if TYPE_CHECKING:
    from deeprm.induction.inducer import Inducer

ENCODING = resources.files("deeprm.induction").joinpath("rm.lp").read_text(encoding="utf-8")
POLL = 0.02  # seconds between checks of the prover while LearnRM's own solver searches


class Solver:
    """One clingo ``Control`` at ``n`` states, grounded on a growing set of examples."""

    def __init__(self, inducer: Inducer, n: int, maxpos: int | None = None,
                 configuration: str | None = None) -> None:
        self.inducer, self.n = inducer, n
        tree = inducer.tree
        self.maxpos = maxpos or max((len(lab) for lab in tree.labels), default=1)
        self.first_use = inducer.symmetry == "first-use"  # rm.lp's firstuse
        configuration = configuration or inducer.configuration
        args = [f"--configuration={configuration}", "--seed=0", "-c", f"n={n}",
                "-c", f"noise={inducer.noise}", "-c", f"maxpos={self.maxpos}",
                "-c", f"firstuse={int(self.first_use)}"]
        self.ctl = clingo.Control(args, logger=lambda code, msg: None)
        self.ctl.add("base", [], ENCODING)
        self.ctl.add("base", [], " ".join(f"prop({i})." for i in range(len(inducer.propositions))))
        self.ctl.ground([("base", [])])
        self.step = 0
        self.nodes: set[int] = {0}  # tree nodes grounded in this solver
        self.labels: set[int] = set()
        self.marks: set[int] = set()  # example nodes grounded
        self.last = 0  # the tree node grounded last (the grounding order: rm.lp's order/3)
        self.timed_out = False

    def ground(self, examples: list[int]) -> None:
        """Ground the paths to ``examples`` and their marks as the next batch."""
        t, k, prop = self.inducer.tree, self.step + 1, self.inducer._prop
        facts = []
        for ex in examples:
            for c in t.path(ex):
                if c in self.nodes:
                    continue
                self.nodes.add(c)
                lid = t.via[c]
                if lid not in self.labels:
                    self.labels.add(lid)
                    facts.append(f"label({lid},{k}).")
                    facts += [f"lab({lid},{prop[p]})." for p in sorted(t.labels[lid])]
                facts.append(f"node({c},{k}). child({t.parent[c]},{c},{lid},{k}).")
                if self.first_use:
                    facts.append(f"order({self.last},{c},{k}).")
                    self.last = c
            if ex not in self.marks:
                self.marks.add(ex)
                for kind in ("accept", "reject"):
                    if ex in getattr(t, kind):
                        facts.append(f"{kind}({ex},{t.weight[ex, kind]},{k}).")
        if not facts:
            return
        self.step = k
        self.ctl.add(f"data{k}", [], "\n".join(facts))
        self.ctl.ground([(f"data{k}", []), ("examples", [clingo.Number(k)])])

    def solve(self, deadline: float | None, optimise: bool, conflicts: int | None,
              stop: Callable[[], bool] | None = None) -> tuple[bool | None, list | None, bool]:
        """(sat, or None if the deadline, the conflict budget or ``stop()`` came first; the
        last model's symbols; whether the search finished, i.e. an optimum or UNSAT was
        proven). ``stop`` is polled every ``POLL`` seconds."""
        conf = self.ctl.configuration.solve
        conf.opt_mode = "opt" if optimise else "ignore"
        conf.solve_limit = "umax" if conflicts is None else str(conflicts)
        models: list = []
        with self.ctl.solve(on_model=lambda m: models.append(m.symbols(shown=True)),
                            async_=True) as handle:
            done = stopped = False
            while not (done or stopped):
                left = None if deadline is None else deadline - time.perf_counter()
                if left is not None and left <= 0:
                    break
                wait = POLL if stop is not None else (-1.0 if left is None else left)
                done = handle.wait(wait if left is None else min(wait, left))
                stopped = not done and stop is not None and stop()
            if not done:
                handle.cancel()
            result = handle.get()
        self.timed_out = not done and not stopped
        if models:
            return True, models[-1], done and not result.unknown
        if done and result.unsatisfiable:
            return False, None, True
        return None, None, False


class Prover:
    """A solver on all examples at ``n`` states, grounded and searching on threads of its
    own from construction until :meth:`close`; :attr:`unsat` turns True once it has proven
    that no RM with ``n`` states fits (its models are ignored: see the module docstring).
    It reads the inducer's prefix tree, which no one changes during a LearnRM call."""

    def __init__(self, inducer: Inducer, n: int, maxpos: int, configuration: str) -> None:
        self._lock = threading.Lock()
        self._handle: clingo.SolveHandle | None = None
        self._closed = False
        self._result: bool | None = None  # None while it searches; then: was it UNSAT?
        # grounding all examples takes ~1 s on large trees: off the caller's thread
        self._thread = threading.Thread(target=self._start, daemon=True,
                                        args=(inducer, n, maxpos, configuration))
        self._thread.start()

    def _start(self, inducer: Inducer, n: int, maxpos: int, configuration: str) -> None:
        solver = Solver(inducer, n, maxpos=maxpos, configuration=configuration)
        solver.ground(inducer.tree.examples())
        conf = solver.ctl.configuration.solve
        conf.opt_mode, conf.solve_limit = "ignore", "umax"
        with self._lock:
            if not self._closed:
                self.solver = solver
                self._handle = solver.ctl.solve(async_=True)

    @property
    def unsat(self) -> bool:
        handle = self._handle
        if self._result is None and handle is not None and handle.wait(0):
            self._result = bool(handle.get().unsatisfiable)
        return bool(self._result)

    def wait(self, timeout: float) -> bool:
        """Wait up to ``timeout`` seconds for the search to end; whether it has."""
        deadline = time.perf_counter() + timeout
        self._thread.join(timeout)
        handle = self._handle
        return handle is not None and handle.wait(max(deadline - time.perf_counter(), 0.0))

    def close(self) -> None:
        """Stop the search (if it has started) and free the solver."""
        with self._lock:
            self._closed = True
            handle = self._handle
        if handle is not None:
            handle.cancel()
            handle.get()
            handle.__exit__(None, None, None)  # the handle's context-manager close
        self._thread.join()
