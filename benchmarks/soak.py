"""Soak benchmark: a long run's memory, sampled at every evaluation.

    python benchmarks/soak.py                           # 1,000,000 transitions per agent
    python benchmarks/soak.py --steps 300000 --task three-buttons --rm learnt
    python benchmarks/soak.py --report runs/soak        # re-print a finished (or running) run

Trains one run through ``train.py`` (a fresh interpreter, as a user runs it), then reads its
``timing.jsonl``, where every evaluation row carries the process's resident memory
(``rss_mb``). Prints the RSS at 100k transitions per agent (by then the default 100k replay
is full, so what the run holds for good is allocated) and at a few later points, each as a
ratio to the 100k value: a run that keeps no more than it needs stays within a few percent.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from deeprm.config import Config  # noqa: E402

REFERENCE = 100_000  # transitions per agent: the replay (default 100k) is full by then


def run(args: argparse.Namespace) -> Path:
    out = Path(args.out)
    cmd = [sys.executable, str(ROOT / "train.py"), "--task", args.task, "--rm", args.rm,
           "--steps", str(args.steps), "--eval-every", str(args.eval_every), "--seed",
           str(args.seed), "--rerun", "off", "--out", str(out)]
    if (out / "config.json").exists():
        cmd = [sys.executable, str(ROOT / "train.py"), "--resume", str(out)]
    print(" ".join(cmd[1:]), flush=True)
    subprocess.run(cmd, check=True, cwd=ROOT)
    return out


def report(run_dir: Path) -> int:
    path = run_dir / "timing.jsonl"
    rows = [json.loads(x) for x in path.read_text().splitlines() if x.strip()]
    rows = [r for r in rows if r.get("rss_mb") is not None]
    if not rows:
        print(f"{path}: no evaluation with an RSS figure yet", file=sys.stderr)
        return 2
    ref = next((r for r in rows if r["step"] >= REFERENCE), rows[0])
    last = rows[-1]
    picks = [ref] + [r for r in rows if r["step"] > ref["step"]][:: max(1, len(rows) // 8)]
    if picks[-1] is not last:
        picks.append(last)
    cfg = Config.load(run_dir / "config.json")
    print(f"\n{cfg.task} --rm {cfg.rm} --agent {cfg.agent}, {cfg.run.steps:,} "
          f"transitions per agent, replay {cfg.learner.buffer_size:,}\n")
    print("| transitions per agent | RSS (MiB) | vs RSS at the reference |")
    print("|---:|---:|---:|")
    for r in picks:
        print(f"| {r['step']:,} | {r['rss_mb']:.1f} | {r['rss_mb'] / ref['rss_mb']:.3f} |")
    peak = max(r["rss_mb"] for r in rows if r["step"] >= ref["step"])
    print(f"\nreference: {ref['step']:,} transitions, {ref['rss_mb']:.1f} MiB; highest after "
          f"it {peak:.1f} MiB ({peak / ref['rss_mb']:.3f}x); last {last['rss_mb']:.1f} MiB "
          f"({last['rss_mb'] / ref['rss_mb']:.3f}x)")
    return 0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--task", default="rendezvous")
    p.add_argument("--rm", default="learnt", choices=["learnt", "provided", "none", "global"])
    p.add_argument("--steps", type=int, default=1_000_000)
    p.add_argument("--eval-every", type=int, default=20_000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="runs/soak")
    p.add_argument("--report", metavar="RUN_DIR", help="only print the table of RUN_DIR")
    args = p.parse_args(argv)
    if args.report:
        return report(Path(args.report))
    if args.steps <= REFERENCE:
        p.error(f"--steps must exceed the {REFERENCE:,}-transition reference")
    return report(run(args))


if __name__ == "__main__":
    sys.exit(main())
