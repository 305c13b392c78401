"""``inducer.Inducer``'s options, checked: one clear error for a value of the wrong kind or
out of range (all of them at once), before anything is built."""

from __future__ import annotations

import importlib.util
from collections.abc import Mapping

FULL_SOLVERS = ("cadical", "clingo")  # the hand-over's solver on all examples
SYMMETRY = ("bfs", "first-use")  # rm.lp's symmetry breakings (firstuse = 0 / 1)
CLASP_CONFIGURATIONS = ("auto", "frumpy", "jumpy", "tweety", "handy", "crafty", "trendy",
                        "many")
FLAGS = ("incremental", "subset", "optimise", "direct", "suffix_pairs", "shared_subtrees",
         "unread_stay", "hand_over_at_once")
AUTO_FLAGS = ("head_start", "cube_helper")  # True, False or None (by the CPUs)
LEAST = {"max_states": 2, "noise": 0, "opt_conflicts": 1, "slice_conflicts": 1, "batch": 1,
         "cube_events": 0}  # integer options and their least values


def _integer(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def problems(opts: Mapping[str, object]) -> list[str]:
    """What is wrong with ``opts`` (``Inducer``'s keyword arguments by name, plus
    ``propositions``), one sentence each; empty if nothing is."""
    out = []
    props = opts.get("propositions", ())
    if not props or len(set(props)) != len(props):
        out.append(f"propositions must be distinct and non-empty: {props}")
    for name in FLAGS + AUTO_FLAGS:
        value = opts.get(name, True)
        if not isinstance(value, bool) and not (value is None and name in AUTO_FLAGS):
            extra = " or None" if name in AUTO_FLAGS else ""
            out.append(f"{name} must be True or False{extra}, got {value!r}")
    for name, least in LEAST.items():
        value = opts.get(name, least)
        if not _integer(value) or value < least:
            out.append(f"{name} must be an integer >= {least}, got {value!r}")
    timeout = opts.get("timeout")
    if timeout is not None and (isinstance(timeout, bool)
                                or not isinstance(timeout, (int, float)) or timeout <= 0):
        out.append(f"timeout must be a positive number of seconds, got {timeout!r}")
    if opts.get("symmetry", "bfs") not in SYMMETRY:
        out.append(f"symmetry must be one of {', '.join(SYMMETRY)}, "
                   f"got {opts['symmetry']!r}")
    for rung in opts.get("degree_rungs", ()):
        if (not isinstance(rung, (tuple, list)) or len(rung) != 2
                or not all(_integer(x) for x in rung) or rung[0] < 0 or rung[1] < 1):
            out.append(f"degree_rungs must be (K, conflicts) pairs of integers, K >= 0 and "
                       f"conflicts >= 1, got {rung!r}")
    solver = opts.get("full_solver", "cadical")
    if solver not in FULL_SOLVERS:
        out.append(f"full_solver must be one of {', '.join(FULL_SOLVERS)}, got {solver!r}")
    elif solver == "cadical" and importlib.util.find_spec("pysat") is None:
        out.append("full_solver='cadical' needs python-sat (pip install python-sat); "
                   "full_solver='clingo' needs nothing more")
    for what in ("configuration", "prover"):
        conf = opts.get(what)
        if conf is not None and conf not in CLASP_CONFIGURATIONS:
            out.append(f"{what} must be one of clasp's configurations "
                       f"({', '.join(CLASP_CONFIGURATIONS)}), got {conf!r}")
    return out


def check(opts: Mapping[str, object]) -> None:
    """Raise one ``ValueError`` naming every problem of :func:`problems`."""
    found = problems(opts)
    if found:
        raise ValueError("; ".join(found))
