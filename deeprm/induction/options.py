"""LearnRM's options (``inducer.Inducer``) as one frozen dataclass, checked on construction:
a value of the wrong kind or out of range gets one ``ValueError`` naming every such value
at once, before anything is built.

The paper's LearnRM needs only ``max_states`` and ``timeout``; the rest choose how the
minimal RM is found (never which: every setting learns an RM with the fewest states),
and each is explained in ``inducer``'s module docstring and measured in docs/decisions.md.
"""

from __future__ import annotations

import importlib.util
import math
from dataclasses import dataclass, fields

from deeprm.induction.cubes import CUBE_EVENTS
from deeprm.induction.search import DEGREE_RUNGS

FULL_SOLVERS = ("cadical", "clingo")  # the hand-over's solver on all examples
SYMMETRY = ("bfs", "first-use")  # rm.lp's symmetry breakings (firstuse = 0 / 1)
CLASP_CONFIGURATIONS = ("auto", "frumpy", "jumpy", "tweety", "handy", "crafty", "trendy",
                        "many")
AUTO_FLAGS = ("head_start", "cube_helper")  # True, False or None (by the CPUs)
LEAST = {"max_states": 2, "noise": 0, "opt_conflicts": 1, "slice_conflicts": 1, "batch": 1,
         "cube_events": 0}  # integer options and their least values


@dataclass(frozen=True)
class InducerOptions:
    """How LearnRM searches; see ``deeprm.induction.inducer`` for each option."""

    max_states: int = 16  # the most states tried before giving up ("max_states")
    timeout: float | None = None  # seconds per state count (None: no limit)
    anytime: bool = True  # on a timeout, an RM with more states that fits, not proven minimal
    noise: int = 0  # example traces the RM may misclassify
    incremental: bool = True  # one clingo Control per count, grown by multi-shot grounding
    subset: bool = True  # clingo on a growing subset of the examples
    optimise: bool = True  # fewest edges, then literals, among minimal-state RMs
    opt_conflicts: int = 20_000
    slice_conflicts: int = 20_000  # a subset round past this hands the count over
    batch: int = 16  # examples per subset round
    configuration: str = "handy"  # clasp's configuration
    prover: str | None = None  # a second clasp refuting a hard count (off)
    direct: bool = True  # two states decided in Python where the answer is certain
    symmetry: str = "bfs"
    full_solver: str = "cadical"  # who settles a handed-over count
    head_start: bool | None = None  # CaDiCaL ahead of the hand-over (None: 2+ CPUs)
    suffix_pairs: bool = True
    shared_subtrees: bool = True
    unread_stay: bool = True
    degree_rungs: tuple[tuple[int, int], ...] = DEGREE_RUNGS
    cube_events: int = CUBE_EVENTS
    cube_helper: bool | None = None  # a second CaDiCaL on the cubes (None: 2+ CPUs)
    hand_over_at_once: bool = True

    def __post_init__(self) -> None:
        found = problems(self)
        if found:
            raise ValueError("; ".join(found))
        object.__setattr__(self, "degree_rungs", tuple(tuple(r) for r in self.degree_rungs))


FLAGS = tuple(f.name for f in fields(InducerOptions)
              if f.type == "bool")  # plain True / False options


def _integer(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def problems(opts: InducerOptions) -> list[str]:
    """What is wrong with ``opts``, one sentence each; empty if nothing is."""
    out = []
    for name in FLAGS + AUTO_FLAGS:
        value = getattr(opts, name)
        if not isinstance(value, bool) and not (value is None and name in AUTO_FLAGS):
            extra = " or None" if name in AUTO_FLAGS else ""
            out.append(f"{name} must be True or False{extra}, got {value!r}")
    for name, least in LEAST.items():
        value = getattr(opts, name)
        if not _integer(value) or value < least:
            out.append(f"{name} must be an integer >= {least}, got {value!r}")
    timeout = opts.timeout
    if timeout is not None and (isinstance(timeout, bool) or not isinstance(timeout, (int, float))
                                or not math.isfinite(timeout) or timeout <= 0):
        out.append(f"timeout must be a positive number of seconds, got {timeout!r}")
    if opts.symmetry not in SYMMETRY:
        out.append(f"symmetry must be one of {', '.join(SYMMETRY)}, got {opts.symmetry!r}")
    for rung in opts.degree_rungs:
        if (not isinstance(rung, (tuple, list)) or len(rung) != 2
                or not all(_integer(x) for x in rung) or rung[0] < 0 or rung[1] < 1):
            out.append(f"degree_rungs must be (K, conflicts) pairs of integers, K >= 0 and "
                       f"conflicts >= 1, got {rung!r}")
    if opts.full_solver not in FULL_SOLVERS:
        out.append(f"full_solver must be one of {', '.join(FULL_SOLVERS)}, "
                   f"got {opts.full_solver!r}")
    elif opts.full_solver == "cadical" and importlib.util.find_spec("pysat") is None:
        out.append("full_solver='cadical' needs python-sat (pip install python-sat); "
                   "full_solver='clingo' needs nothing more")
    for what in ("configuration", "prover"):
        conf = getattr(opts, what)
        if conf is not None and conf not in CLASP_CONFIGURATIONS:
            out.append(f"{what} must be one of clasp's configurations "
                       f"({', '.join(CLASP_CONFIGURATIONS)}), got {conf!r}")
    return out
