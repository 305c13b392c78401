"""RM induction benchmark: our clingo inducer against the ground truth and a peer tool.

    python benchmarks/induction.py [--quick] [--timeout 120] [--peer-timeout S]
                                   [--cases NAME ...] [--no-peer] [--no-optimise]
                                   [--prover CONFIG | none] [--repeat K]
                                   [--seeds N] [--symmetry bfs | first-use]
                                   [--full-solver cadical | clingo] [--no-head-start]
                                   [--no-suffix-pairs] [--no-shared-subtrees]
                                   [--no-hand-over-at-once] [--no-unread-stay]
                                   [--json FILE] [--plot FILE]

Cases (``--cases`` takes names or shell patterns, e.g. ``'rand-*'``):

* ``tb-a1`` .. ``tb-a3``, ``rv-a1``, ``rv-a2``: the local RMs of ThreeButtons and
  Rendezvous (N=2), from random-action episodes in each agent's isolated env
  (:func:`~deeprm.envs.collect.collect_isolated`);
* ``tb-global``, ``rv-global``: the global RMs (8 states each) from team episodes under the
  noisy sub-goal policy (:func:`~deeprm.envs.collect.collect_team`);
* ``rand-<n>-s<seed>``: random minimal RMs of n states over 6-10 propositions (``--seeds``
  of them per size, default 2), from 500 label walks each
  (:func:`~deeprm.envs.collect.random_rm`, ``rm_walk_traces``); a table per size
  follows the cases (how many learnt within the budget, median and largest seconds);
* ``<task RM>-walk`` (e.g. ``tb-global-walk``): the same ground-truth RMs from label walks
  (``rm_walk_traces``) instead of episodes. The envs gate every event by the task's progress,
  so in their traces the sub-task's last event (``g``, ``br``, ``g_i``) occurs only at the
  goal and ``u0 -last event-> uA`` is consistent with all of them: the minimal RM learnt
  from episodes has 2 states (Rendezvous' global 4: either goal may come first). Walks put
  events in any order, so the truth's structure is needed to fit them.

Per case: distinct traces (goal / all), prefix-tree nodes, states (truth / learnt), solver
calls, seconds per call (``n:s`` per state count tried; ``(t)`` timed out, ``*`` stopped
with a model whose edge count is not proven minimal, ``p`` refuted first by the prover
thread, ``--prover``) and in total, whether the learnt RM
is equivalent to the truth on single-event labels (finite data need not force that: a
minimal RM consistent with every trace may differ on traces never seen), and the peer
dfa-identify on the same examples (goal traces accepted, incomplete rejected, one symbol
per distinct label, empty labels stripped) with the speed-up of ours over it.

Times are of single runs, except where a run takes under a second (``REPEAT_BELOW``): such
cases are run ``--repeat`` times in all (default 20) on both sides, ours on a fresh
inducer each time and the peer inside its process, back to back, and the fastest run
counts (as timeit: the minimum is the run least disturbed by the rest of the machine).
Below a millisecond a single run measures mostly cold caches, not the algorithm: on tb-a1
ours took 9-14 us as the best of 5 and 6.1-6.5 us as the best of 20, over four runs each.

``--timeout`` is each case's time budget for ours (all solver calls together) and for the
peer (killed after it; ``--peer-timeout`` sets the peer's apart). The peer
runs in its own venv, ``benchmarks/peers/venv``, created on first use: it pins packages the
project must not inherit, so it is never a dependency of ``deeprm``. Progress goes to
stderr, the table to stdout.
"""

from __future__ import annotations

import fnmatch
import gc
import json
import math
import statistics
import time

import induction_plot  # benchmarks/induction_plot.py
import torch
from induction_args import parse  # benchmarks/induction_args.py
from induction_cases import Case, cases  # benchmarks/induction_cases.py
from induction_peer import REPEAT_BELOW, log, peer_python, run_peer, secs, speed_up

from deeprm.induction.inducer import Inducer
from deeprm.induction.result import OUTCOMES, CallStats
from deeprm.induction.traces import TraceSet, strip_empty
from deeprm.rm import RewardMachine, equivalent
from deeprm.training.rundir import write_atomic

MAX_STATES = 16
COLUMNS = ("case", "episodes/walks", "traces (goal/all)", "tree", "states (truth/learnt)", "calls",
           "s per call (n:s)", "total s", "equivalent", "dfa-identify s (states)", "speed-up")


# -- ours --------------------------------------------------------------------------------------
def inducer_for(traces: TraceSet, propositions: tuple[str, ...], budget: float,
                optimise: bool, **options) -> Inducer:
    """A fresh inducer with ``traces`` added (not timed: Algorithm 1 adds traces as they
    come, and the peer's examples are likewise prepared before its clock starts).
    ``options``: more of :class:`Inducer`'s keywords (prover, symmetry, full_solver,
    head_start, suffix_pairs, shared_subtrees, unread_stay, hand_over_at_once)."""
    # anytime=False: the benchmark times the proof of minimality, not a fallback RM
    inducer = Inducer(propositions, max_states=MAX_STATES, timeout=budget,
                      optimise=optimise, anytime=False, **options)
    inducer.add(traces)
    return inducer


def learn(inducer: Inducer, budget: float, name: str | None = None
          ) -> tuple[RewardMachine | None, str, list, int]:
    """LearnRM with ``budget`` seconds for the whole case (``Inducer.learn(budget=...)``):
    ``(rm, status, calls, tree nodes)``. With ``name``, each state count that took a
    second or more goes to stderr as it is settled."""
    def settled(c: CallStats) -> None:
        if name is not None and c.seconds >= 1:
            mark = f" [{_mark(c)}]" if _mark(c) else ""
            log(f"[{name}] {c.n_states} states: {OUTCOMES[c.sat]} in {secs(c.seconds)} s{mark}")

    res = inducer.learn(budget=budget, on_count=settled)
    return res.rm, res.status, res.calls, res.tree_nodes


def _mark(call: object) -> str:
    """``(t)``: timed out without a model; ``*``: stopped with a model not proven optimal
    (fewest edges); the state count of a call with a model is minimal either way; ``p``:
    refuted by the prover thread first; ``d``: decided without clingo (two states,
    ``deeprm.induction.two_state``); ``h``: refuted where CaDiCaL's cubes met its helper's
    (``deeprm.induction.cubes``)."""
    if getattr(call, "sat", None) is None:
        return "(t)"
    if getattr(call, "direct", False):
        return "d"
    if getattr(call, "refuted_by_prover", False):
        return "p"
    if getattr(call, "helped", False):
        return "h"
    return "" if getattr(call, "optimal", True) else "*"


def warm_up() -> None:
    """One small LearnRM run before any timing, so that the first case does not pay the
    process's one-time costs (first calls into clingo and the RM code); the peer's runner
    likewise imports its solver before its clock starts."""
    for goal in (["a"], ["a", "b"]):  # two states without clingo; three with it
        traces = TraceSet(("a", "b"))
        traces.add_goal([frozenset(p) for p in goal])
        traces.add_incomplete([frozenset("b")])
        Inducer(("a", "b")).learn(traces)


def run_ours(case: Case, traces: TraceSet, budget: float, optimise: bool, repeat: int = 1,
             **options) -> dict:
    def fresh() -> Inducer:
        return inducer_for(traces, case.truth.propositions, budget, optimise, **options)

    learnt, status, calls, tree = learn(fresh(), budget, case.name)
    seconds = sum(c.seconds for c in calls)
    runs = 1
    if learnt is not None and seconds < REPEAT_BELOW and repeat > 1:
        # the same work again on fresh inducers, back to back as the peer's repeats; they
        # get the distinct stripped traces, the same examples (the inducer strips and
        # de-duplicates them itself), so that making them is cheap
        traces = TraceSet(traces.propositions, goal={strip_empty(t) for t in traces.goal},
                          incomplete={strip_empty(t) for t in traces.incomplete})
        inducers = [fresh() for _ in range(repeat - 1)]
        gc.collect()
        gc.disable()  # as timeit: no collection inside the timed runs
        try:
            while inducers:
                again = learn(inducers.pop(), budget)[2]  # dropped after: frees its solver
                runs += 1
                if (t := sum(c.seconds for c in again)) < seconds:
                    calls, seconds = again, t
        finally:
            gc.enable()
    if learnt is None:
        states, equiv = f"{case.truth.n_states} / ?", f"- ({status})"
    else:
        states = f"{case.truth.n_states} / {learnt.n_states}"
        equiv = "yes" if equivalent(learnt, case.truth, labels="events")[0] else "no"
    per_call = " ".join(f"{c.n_states}:{secs(c.seconds)}{_mark(c)}" for c in calls)
    best = f", best of {runs}" if runs > 1 else ""
    log(f"[{case.name}] ours: {status}, states {states}, {secs(seconds)} s{best}")
    return {"tree": str(tree), "states": states, "calls": str(len(calls)),
            "per_call": per_call, "total": secs(seconds), "equivalent": equiv,
            "_seconds": seconds, "_ok": learnt is not None,
            "_json": {"name": case.name, "truth_states": case.truth.n_states,
                      "status": status, "seconds": seconds,
                      "learnt_states": None if learnt is None else learnt.n_states,
                      "calls": [{"states": c.n_states, "sat": c.sat, "seconds": c.seconds,
                                 "mark": _mark(c)} for c in calls]}}


SIZE_COLUMNS = ("states", "cases", "learnt", "learnt = truth's size", "median s", "max s")


def per_size(runs: list[tuple[int, dict]]) -> list[list[str]]:
    """One row per truth size: cases, how many were learnt within the budget, how many of
    those have the truth's state count (finite data may allow fewer), and the median and
    largest seconds, timeouts counted as infinitely slow (so a median "timeout" means half
    or more ran out)."""
    rows = []
    for size in sorted({n for n, _ in runs}):
        mine = [r for n, r in runs if n == size]
        times = sorted(r["_seconds"] if r["_ok"] else math.inf for r in mine)
        learnt = [r for r in mine if r["_ok"]]
        same = sum(r["states"].endswith(f"/ {size}") for r in learnt)
        rows.append([str(size), str(len(mine)), str(len(learnt)), str(same),
                     _secs_or_timeout(statistics.median(times)), _secs_or_timeout(times[-1])])
    return rows


def _secs_or_timeout(seconds: float) -> str:
    return "timeout" if math.isinf(seconds) else secs(seconds)


# -- table -------------------------------------------------------------------------------------
def table(rows: list[list[str]], columns: tuple[str, ...] = COLUMNS) -> str:
    lines = ["| " + " | ".join(columns) + " |", "|" + "|".join("---" for _ in columns) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    ap, args = parse(argv, __doc__.split("\n\n")[0])
    prover = None if args.prover == "none" else args.prover
    peer_timeout = args.timeout if args.peer_timeout is None else args.peer_timeout
    torch.set_num_threads(1)
    warm_up()
    selected = [c for c in cases(args.quick, args.seeds)
                if not args.cases or any(fnmatch.fnmatch(c.name, p) for p in args.cases)]
    if not selected:
        ap.error(f"no case matches {' '.join(args.cases)}")
    python, why = (None, "skipped (--no-peer)") if args.no_peer else peer_python()
    if python is None:
        log(f"dfa-identify unavailable: {why}")
    rows, random_runs, ours_runs = [], [], []
    for case in selected:
        t0 = time.perf_counter()
        traces = case.make()
        log(f"[{case.name}] {case.episodes} episodes or walks -> {len(traces.goal)} goal / "
            f"{len(traces)} traces in {time.perf_counter() - t0:.1f} s")
        gc.collect()  # not inside the timed calls: making the traces left garbage behind
        ours = run_ours(case, traces, args.timeout, args.optimise, args.repeat, prover=prover,
                        symmetry=args.symmetry, full_solver=args.full_solver,
                        head_start=args.head_start, suffix_pairs=args.suffix_pairs,
                        shared_subtrees=args.shared_subtrees, unread_stay=args.unread_stay,
                        cube_events=args.cube_events,
                        cube_helper=args.cube_helper, hand_over_at_once=args.hand_over_at_once,
                        **({} if args.degree_rungs else {"degree_rungs": ()}))
        peer, speedup = "unavailable", "-"
        if python is not None:
            peer, peer_s = run_peer(python, traces, peer_timeout, args.repeat)
            log(f"[{case.name}] dfa-identify: {peer}")
            speedup = speed_up(ours["_seconds"] if ours["_ok"] else None, peer_s,
                               peer_timeout if peer.startswith("timeout") else None)
        rows.append([case.name, str(case.episodes), f"{len(traces.goal)}/{len(traces)}",
                     ours["tree"], ours["states"], ours["calls"], ours["per_call"],
                     ours["total"], ours["equivalent"], peer, speedup])
        ours_runs.append(ours)
        if case.name.startswith("rand-"):
            random_runs.append((case.truth.n_states, ours))
    print(table(rows))
    if random_runs:
        print(f"\nRandom RMs per size ({args.timeout:g} s budget each; a timeout counts as "
              "slower than any learnt run):\n")
        print(table(per_size(random_runs), SIZE_COLUMNS))
    if python is None:
        print(f"\ndfa-identify: {why}")
    done = [r["_json"] for r in ours_runs]
    if args.json is not None:
        write_atomic(args.json, json.dumps({"budget": args.timeout, "cases": done},
                                           indent=1) + "\n")
        log(f"wrote {args.json}")
    if args.plot is not None:
        induction_plot.plot(done, args.plot, f"LearnRM per state count ({args.timeout:g} s "
                            f"budget a case)")
        log(f"wrote {args.plot}")


if __name__ == "__main__":
    main()
