"""The command line of ``benchmarks/induction.py``: its flags, their defaults and checks."""

from __future__ import annotations

import argparse
from pathlib import Path

from induction_peer import REPEAT_BELOW  # benchmarks/induction_peer.py

from deeprm.induction.cubes import CUBE_EVENTS
from deeprm.induction.options import CLASP_CONFIGURATIONS, FULL_SOLVERS, SYMMETRY

# the CNF's and LearnRM's choices that are on by default (--no-FLAG: off)
SWITCHES = (
    ("suffix-pairs", "CaDiCaL's CNF with its suffix-pair clauses (the default); "
     "--no-suffix-pairs: without them (Inducer(suffix_pairs=False))"),
    ("shared-subtrees", "tree nodes with equal subtrees share CaDiCaL's variables (the "
     "default; cnf.subtree_classes); --no-shared-subtrees: a node's own"),
    ("degree-rungs", "CaDiCaL first under out-degree bounds (the default; "
     "search.solve_by_degree); --no-degree-rungs: without them"),
    ("unread-stay", "CaDiCaL's CNF makes every transition no example reads a stay (the "
     "default; cnf.unread_stays); --no-unread-stay: leaves them free"),
    ("hand-over-at-once", "a state count after a handed-over one goes to CaDiCaL on all "
     "examples at once (the default; Inducer(hand_over_at_once=...)); "
     "--no-hand-over-at-once: subset rounds first at every count"),
)


def parse(argv: list[str] | None, description: str
          ) -> tuple[argparse.ArgumentParser, argparse.Namespace]:
    """The parser (for later errors, e.g. a pattern that matches no case) and the checked
    arguments; a bad value exits with argparse's usage line and the problem."""
    ap = argparse.ArgumentParser(description=description)
    ap.add_argument("--quick", action="store_true", help="fewer traces and cases")
    ap.add_argument("--timeout", type=float, default=120.0, help="seconds per case")
    ap.add_argument("--peer-timeout", type=float, help="seconds per case for dfa-identify "
                    "(default: --timeout)")
    ap.add_argument("--repeat", type=int, default=20, help="runs of a case that takes under "
                    f"{REPEAT_BELOW:g} s, on both sides; the fastest counts (default 20)")
    ap.add_argument("--cases", nargs="+", metavar="NAME", help="case names or patterns")
    ap.add_argument("--seeds", type=int, help="random RMs per size, rand-<n>-s0 .. "
                    "s<seeds-1> (default 2; 1 with --quick)")
    ap.add_argument("--no-peer", action="store_true", help="skip dfa-identify")
    ap.add_argument("--no-optimise", dest="optimise", action="store_false",
                    help="take the first RM with the fewest states, without minimising its "
                         "edges (the last call then stops at its first model)")
    ap.add_argument("--prover", default="none", choices=("none", *CLASP_CONFIGURATIONS),
                    help="clasp configuration (e.g. trendy) of "
                    "a second solver thread that may refute hard state counts first "
                    "(deeprm.induction.solver.Prover); none: one thread (the default)")
    ap.add_argument("--symmetry", default="bfs", choices=SYMMETRY,
                    help="the encoding's symmetry breaking (Inducer(symmetry=...)): bfs "
                    "(states in breadth-first order of the RM, the default) or first-use "
                    "(in order of first use by the prefix-tree nodes)")
    ap.add_argument("--full-solver", default="cadical", choices=FULL_SOLVERS,
                    help="who settles a state count handed over to all examples "
                    "(Inducer(full_solver=...)): cadical (single-event traces; the default) "
                    "or clingo")
    ap.add_argument("--no-head-start", dest="head_start", action="store_false",
                    help="start CaDiCaL only when the subset rounds hand a state count over, "
                    "never beside them (Inducer(head_start=False): one core)")
    for flag, text in SWITCHES:  # on by default; --no-FLAG turns one off
        ap.add_argument(f"--{flag}", action=argparse.BooleanOptionalAction, default=True,
                        help=text)
    ap.add_argument("--cube-helper", action=argparse.BooleanOptionalAction, default=None,
                    help="a second CaDiCaL refuting a count's cubes from the other end where "
                    "a core is free (the default on 2+ CPUs; induction.cubes); "
                    "--no-cube-helper: without it")
    ap.add_argument("--cube-events", type=int, default=CUBE_EVENTS,
                    help=f"u0's events whose targets split CaDiCaL's search without a bound "
                    f"(Inducer(cube_events=...), default {CUBE_EVENTS}; 0: one search, no helper)")
    ap.add_argument("--json", type=Path, metavar="FILE", help="also write each case's "
                    "state counts, outcomes and seconds as JSON (benchmarks/induction_plot.py)")
    ap.add_argument("--plot", type=Path, metavar="FILE", help="also draw them as a PNG: "
                    "seconds per state count and so far, against the goals")
    args = ap.parse_args(argv)
    for out in (args.json, args.plot):
        if out is not None and not out.resolve().parent.is_dir():
            ap.error(f"{out}: its folder does not exist")
    if args.cube_events < 0:
        ap.error(f"--cube-events must be >= 0, got {args.cube_events}")
    if args.repeat < 1:
        ap.error(f"--repeat must be >= 1, got {args.repeat}")
    if args.seeds is not None and args.seeds < 1:
        ap.error(f"--seeds must be >= 1, got {args.seeds}")
    return ap, args
