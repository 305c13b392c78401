"""What each grounding and solving choice of the inducer buys (prints a table).

    python benchmarks/induction_ablation.py [--quick]

1. Example compression: raw label steps of the traces, distinct traces after
   de-duplication, prefix-tree nodes without and with empty labels stripped.
2. Solving one trace set: counterexample-guided subsets in a multi-shot solver (default)
   vs all examples grounded at once (``subset=False``).
3. Algorithm 1's pattern, traces arriving in 10 batches and LearnRM after each: one
   incremental inducer kept across calls vs a fresh inducer for every call.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

from deeprm.envs.collect import collect_isolated
from deeprm.envs.named import get_map
from deeprm.induction.inducer import Inducer
from deeprm.induction.result import InductionResult
from deeprm.induction.synthetic import rm_walk_traces
from deeprm.induction.traces import TraceSet, strip_empty
from deeprm.induction.tree import PrefixTree, build_tree
from deeprm.rm import task_rms


def compression(ts: TraceSet) -> tuple[int, int, int, int]:
    raw = sum(len(t) for t in ts.goal) + sum(len(t) for t in ts.incomplete)
    unstripped = PrefixTree()
    for t in ts.goal | ts.incomplete:
        unstripped.insert(t)
    stripped = build_tree(ts)
    distinct = len({strip_empty(t) for t in ts.goal | ts.incomplete})
    return raw, distinct, unstripped.n_nodes, stripped.n_nodes


TIMEOUT = 120.0  # seconds per state count; a timed-out cell prints as ">T"


def timed(fn: Callable[[], object]) -> tuple[float, object]:
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def cell(seconds: float, result: InductionResult) -> str:
    return f"{seconds:.2f}s" if result.status == "ok" else f">{TIMEOUT:.0f}s/state"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    tb_global, tb_local = task_rms("three-buttons", 3)
    walks = 600 if args.quick else 2000
    cases = {
        "A2 env (256 random episodes)": collect_isolated(get_map("three-buttons"), 1, 256),
        "A2 label walks (400)": rm_walk_traces(tb_local[1], 400, seed=0),
        f"global TB label walks ({walks})": rm_walk_traces(tb_global, walks, seed=0,
                                                         length=(5, 60)),
    }
    print(f"{'case':<32} {'raw steps':>10} {'distinct':>9} {'tree nodes':>11} "
          f"{'stripped':>9}")
    for name, ts in cases.items():
        raw, distinct, unstripped, stripped = compression(ts)
        print(f"{name:<32} {raw:>10} {distinct:>9} {unstripped:>11} {stripped:>9}")

    print(f"\n{'case':<32} {'subsets, multi-shot':>20} {'all examples':>13}  states")
    for name, ts in cases.items():
        a, ra = timed(lambda ts=ts: Inducer(ts.observed, timeout=TIMEOUT,
                                                    anytime=False).learn(ts))
        b, rb = timed(lambda ts=ts: Inducer(ts.observed, subset=False, incremental=False,
                                            timeout=TIMEOUT, anytime=False).learn(ts))
        states = [r.rm.n_states if r.rm else "-" for r in (ra, rb)]
        print(f"{name:<32} {cell(a, ra):>20} {cell(b, rb):>13}  {states[0]} / {states[1]}",
              flush=True)

    print(f"\n{'case (10 arriving batches)':<32} {'one inducer':>12} {'fresh each call':>16}")
    for name, ts in cases.items():
        items = list(ts)
        batches = [items[i::10] for i in range(10)]

        def run(fresh: bool, ts: TraceSet = ts, batches: list[list] = batches) -> Inducer:
            inducer, seen = Inducer(ts.observed), TraceSet()
            for batch in batches:
                for outcome, trace in batch:
                    seen.add(outcome, trace)
                if fresh:
                    n = inducer.n_states
                    inducer = Inducer(ts.observed)
                    inducer.n_states = n
                inducer.learn(seen)
            return inducer

        a, _ = timed(lambda run=run: run(False))
        b, _ = timed(lambda run=run: run(True))
        print(f"{name:<32} {a:>11.2f}s {b:>15.2f}s")


if __name__ == "__main__":
    main()
