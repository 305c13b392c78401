"""Where LearnRM's time goes: one state count of a case, decided by clingo and by CaDiCaL.

    python benchmarks/refute.py --cases rand-10-s1 [--states 8 9] [--timeout 600]
                                [--seeds N] [--symmetry bfs | first-use] [--solver cadical195]
                                [--event-order frequency | index] [--no-clingo] [--no-sat]
                                [--node-states at-least-one | exactly-one]
                                [--no-suffix-pairs]

Minimality costs a proof that one state fewer cannot fit the traces; near the true size
that proof is where the time goes (docs/benchmarks.md, the induction benchmark; docs/decisions.md).
This asks the same question, "is there an RM with n states?", on all of a case's examples
at each given state count (default: the truth's size minus one) twice, with a timeout each:

* clingo: one solver on ``rm.lp`` (:class:`deeprm.induction.solver.Solver`, as LearnRM's
  solver on all examples, without optimisation), with clasp's own conflict count;
* an independent plain-SAT encoding of the same question (``deeprm.induction.sat``, LearnRM's
  hand-over solver on single-event traces) solved by CaDiCaL through python-sat. It covers
  traces whose labels are single events (every ``rand-*`` and ``*-walk`` case of
  ``benchmarks/induction.py``).

Both sides break the symmetry of the states' names the same way (``--symmetry``: rm.lp's
breadth-first order, the inducer's default, or its first-use order). The CNF numbers the
events by how many tree edges carry them, most first, as in LearnRM (``--event-order
index``: by proposition index, as rm.lp's), and asks each tree node for at least one state
(``--node-states exactly-one``: exactly one, LearnRM's CNF before that), with the
suffix-pair clauses as LearnRM's (``--no-suffix-pairs``: without them,
``Inducer(suffix_pairs=False)``).

Times are of the search alone (clingo's grounding and the CNF's construction excluded).

Both sides answering the same is a check of the encoding; a SAT solver needing as long as
clingo says the proof is hard in itself, not an artefact of our encoding or of clasp.
Cases are those of ``benchmarks/induction.py``. Progress goes to stderr, the table to stdout.
"""

from __future__ import annotations

import argparse
import fnmatch
import time

from induction import cases, log, table  # benchmarks/induction.py

from deeprm.induction.cnf import NODE_STATES
from deeprm.induction.inducer import Inducer
from deeprm.induction.options import SYMMETRY
from deeprm.induction.sat import event_problem, with_order
from deeprm.induction.sat import solve as sat_solve
from deeprm.induction.solver import Solver

COLUMNS = ("case", "tree", "states", "clingo", "clingo conflicts", "CaDiCaL", "CaDiCaL conflicts")


def answer(sat: bool | None, seconds: float, timeout: float) -> str:
    if sat is None:
        return f"timeout ({timeout:.0f} s)"
    return f"{'SAT' if sat else 'UNSAT'} in {seconds:.2f} s"


def run_clingo(inducer: Inducer, n: int, timeout: float) -> tuple[str, str]:
    solver = Solver(inducer, n)
    solver.ground(inducer.tree.examples())
    t0 = time.perf_counter()  # the search only, as on the CaDiCaL side
    sat, _, _ = solver.solve(t0 + timeout, False, None)
    conflicts = int(solver.ctl.statistics["solving"]["solvers"]["conflicts"])
    return answer(sat, time.perf_counter() - t0, timeout), f"{conflicts:,}"


def run_sat(problem: dict, n: int, solver: str, symmetry: str, timeout: float,
            node_states: str = "at-least-one", suffix_pairs: bool = True) -> tuple[str, str]:
    try:
        res = sat_solve({**problem, "n": n, "solver": solver, "symmetry": symmetry,
                         "node_states": node_states, "suffix_pairs": suffix_pairs},
                        time.perf_counter() + timeout)
    except RuntimeError as e:
        return f"error: {str(e).rsplit(': ', 1)[-1][:60]}", "-"
    if res is None:
        return answer(None, timeout, timeout), "-"
    conflicts = "-" if res["conflicts"] is None else f"{res['conflicts']:,}"
    return answer(res["sat"], res["seconds"], timeout), conflicts


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cases", nargs="+", required=True, help="names or shell patterns")
    ap.add_argument("--states", nargs="+", type=int,
                    help="state counts to decide (default: the truth's size minus one)")
    ap.add_argument("--timeout", type=float, default=600.0, help="seconds per call and side")
    ap.add_argument("--symmetry", choices=SYMMETRY, default="bfs",
                    help="symmetry breaking on both sides (rm.lp's)")
    ap.add_argument("--solver", default="cadical195", help="python-sat solver name")
    ap.add_argument("--seeds", type=int, help="random RMs per size, as benchmarks/induction.py's "
                    "--seeds (default 2)")
    ap.add_argument("--event-order", choices=("frequency", "index"), default="frequency",
                    help="the CNF's numbering of the events: on the most tree edges "
                    "first (LearnRM's), or by proposition index (rm.lp's)")
    ap.add_argument("--node-states", choices=NODE_STATES, default="at-least-one",
                    help="the CNF's states per tree node: at least one (LearnRM's) or "
                    "exactly one")
    ap.add_argument("--suffix-pairs", action=argparse.BooleanOptionalAction, default=True,
                    help="the CNF with its suffix-pair clauses (LearnRM's); --no-suffix-pairs: "
                    "without them (Inducer(suffix_pairs=False))")
    ap.add_argument("--no-clingo", action="store_true")
    ap.add_argument("--no-sat", action="store_true")
    args = ap.parse_args(argv)
    if args.states and min(args.states) < 2:
        ap.error("--states must be at least 2 (u0 and uA)")
    if args.seeds is not None and args.seeds < 1:
        ap.error(f"--seeds must be >= 1, got {args.seeds}")
    chosen = [c for c in cases(False, args.seeds)
              if any(fnmatch.fnmatch(c.name, p) for p in args.cases)]
    if not chosen:
        ap.error(f"no case matches {' '.join(args.cases)}")
    rows = []
    for case in chosen:
        inducer = Inducer(case.truth.propositions, symmetry=args.symmetry)
        inducer.add(case.make())
        problem = None
        if not args.no_sat:
            try:
                problem = event_problem(inducer.tree, inducer.propositions)
                if args.event_order == "index":
                    problem = with_order(problem, range(problem["events"]))
            except ValueError as e:
                log(f"[{case.name}] CaDiCaL skipped: {e}")
        for n in args.states or [len(case.truth.states) - 1]:
            log(f"[{case.name}] {n} states ...")
            ours = ("skipped", "-") if args.no_clingo else run_clingo(inducer, n, args.timeout)
            log(f"[{case.name}] {n} states, clingo: {ours[0]} ({ours[1]} conflicts)")
            peer = ("skipped", "-") if problem is None else run_sat(
                problem, n, args.solver, args.symmetry, args.timeout, args.node_states,
                args.suffix_pairs)
            log(f"[{case.name}] {n} states, {args.solver}: {peer[0]} ({peer[1]} conflicts)")
            rows.append([case.name, str(inducer.tree.n_nodes), str(n), *ours, *peer])
    print(table(rows, COLUMNS), flush=True)


if __name__ == "__main__":
    main()
