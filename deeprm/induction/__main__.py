"""``python -m deeprm.induction TRACES.jsonl``: learn the minimal RM of a trace file.

Prints the learnt RM (text format by default; ``--json`` in the RM JSON schema, ``--dot``
for Graphviz) on stdout and, on stderr, each state count tried with its outcome and time
as it is settled, a progress line every ``HEARTBEAT`` seconds while one is at work (for
CaDiCaL on all examples, its cubes refuted so far), and, with ``--noise``, the example
traces the RM gives up (up to 5 of each outcome).
Exit status: 0 learnt (also an RM that fits but is not proven minimal, because a smaller
state count ran out of time: stderr says so), 1 no RM found (timeout or ``--max-states``),
2 bad input.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import threading

from deeprm.induction.inducer import Inducer
from deeprm.induction.result import count_line, progress_line
from deeprm.induction.traces import TraceError, TraceSet, misfits
from deeprm.rm import RewardMachine, RMError, to_dot, to_json, to_text

HEARTBEAT = 10.0  # seconds between progress lines while a state count is at work


def _seconds(text: str) -> float:
    """``--timeout``'s value: a positive, finite number (nan would never time out, and inf
    is no limit at all, which leaving the option out already says)."""
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(
            f"must be a positive, finite number of seconds, got {text!r}")
    return value


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m deeprm.induction",
                                description=__doc__.split("\n")[0].split(": ", 1)[1])
    p.add_argument("traces", help="JSON Lines: {\"outcome\": \"goal\"|\"incomplete\", "
                                  "\"labels\": [[...], ...]} per line")
    p.add_argument("--max-states", type=int, default=16, metavar="N",
                   help="most states to try before giving up, exit 1 (default: 16)")
    p.add_argument("--timeout", type=_seconds, default=None, metavar="S",
                   help="seconds per state count (default: none)")
    p.add_argument("--noise", type=int, default=0, metavar="K",
                   help="tolerate up to K mislabelled example traces")
    p.add_argument("--props", default=None,
                   help="fixed comma-separated proposition set (default: those in the file)")
    fmt = p.add_mutually_exclusive_group()
    fmt.add_argument("--json", action="store_true", help="print the RM in the RM JSON schema")
    fmt.add_argument("--dot", action="store_true", help="print the RM as Graphviz DOT")
    return p


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        props = [p for p in args.props.split(",") if p] if args.props else None
        traces = TraceSet.load(args.traces, props)
        if len(traces) == 0:
            raise TraceError(f"{args.traces}: no traces")
        inducer = Inducer(props or traces.observed, max_states=args.max_states,
                          timeout=args.timeout, noise=args.noise)
        print(f"{len(traces.goal)} goal and {len(traces.incomplete)} incomplete traces, "
              f"propositions {' '.join(inducer.propositions)}", file=sys.stderr)
        result = _learn(inducer, traces)
    except (TraceError, RMError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(result.message + (f", {result.violated} example(s) given up"
                            if result.violated else ""), file=sys.stderr)
    if result.rm is None:
        return 1
    if result.violated:
        _given_up(result.rm, traces)
    print(to_json(result.rm, result.proven_minimal) if args.json else to_dot(result.rm)
          if args.dot else to_text(result.rm), end="" if args.json or args.dot else "")
    return 0


def _learn(inducer: Inducer, traces: TraceSet):
    """``inducer.learn(traces)``, each state count on stderr as it is settled and, from a
    thread of its own, a progress line every ``HEARTBEAT`` seconds while one is at work."""
    done = threading.Event()

    def beat() -> None:
        while not done.wait(HEARTBEAT):
            line = progress_line(inducer.progress())
            if line:
                print(line, file=sys.stderr, flush=True)

    ticker = threading.Thread(target=beat, daemon=True)
    ticker.start()
    try:
        return inducer.learn(traces, on_count=lambda c: print(count_line(c), file=sys.stderr,
                                                              flush=True))
    finally:
        done.set()
        ticker.join()


def _given_up(rm: RewardMachine, traces: TraceSet, show: int = 5) -> None:
    """On stderr: the goal traces ``rm`` does not accept and the incomplete ones it does."""
    for outcome, wrong in zip(("goal", "incomplete"), misfits(rm, traces), strict=True):
        for t in wrong[:show]:
            print(f"  given up: {outcome} {json.dumps([sorted(label) for label in t])}",
                  file=sys.stderr)
        if len(wrong) > show:
            print(f"  given up: {len(wrong) - show} more {outcome} traces", file=sys.stderr)


if __name__ == "__main__":
    sys.exit(main())
