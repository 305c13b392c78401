"""Run the peer tool dfa-identify (SAT-based minimal DFA identification) on one example set.

    benchmarks/peers/venv/bin/python benchmarks/peer_dfa_identify.py < examples.json

Runs inside the peer's own venv (``benchmarks/peers/venv``, made by
``benchmarks/induction.py``), never in the project's: dfa-identify pins versions the project
must not inherit. Reads ``{"accepting": [[symbol, ...], ...], "rejecting": [...]}`` from
stdin (a symbol is any string; here one per distinct non-empty label) and prints
``{"states": n, "seconds": s}`` (``states`` is null if no DFA was found). With ``"repeat": k``
(and ``"repeat_below": s``), a first run under ``s`` seconds is followed by up to k - 1 more
(as many as fit in ``"repeat_budget"`` seconds) and ``seconds`` is the fastest. The parent
enforces the timeout by killing this process.
"""

from __future__ import annotations

import gc
import json
import sys
import time

RECURSION_LIMIT = 100_000  # dfa-identify recurses along the prefix tree of the examples


def main() -> None:
    from dfa_identify import find_dfa

    sys.setrecursionlimit(RECURSION_LIMIT)
    data = json.load(sys.stdin)
    accepting = [tuple(w) for w in data["accepting"]]
    rejecting = [tuple(w) for w in data["rejecting"]]
    t0 = time.perf_counter()
    dfa = find_dfa(accepting=accepting, rejecting=rejecting)
    seconds = time.perf_counter() - t0
    if seconds < data.get("repeat_below", 0.0):
        gc.collect()
        gc.disable()  # as timeit: no collection inside the timed runs
        end = time.perf_counter() + data.get("repeat_budget", float("inf"))
        for _ in range(data.get("repeat", 1) - 1):
            t0 = time.perf_counter()
            if t0 + seconds > end:
                break  # stay well inside the parent's timeout
            find_dfa(accepting=accepting, rejecting=rejecting)
            seconds = min(seconds, time.perf_counter() - t0)
        gc.enable()
    states = None if dfa is None else len(dfa.states())
    json.dump({"states": states, "seconds": seconds}, sys.stdout)
    print()


if __name__ == "__main__":
    main()
