"""Sample efficiency against a baseline commit: env steps to the first team success.

    python benchmarks/sample_efficiency.py --baseline d0cd128
    python benchmarks/sample_efficiency.py --baseline d0cd128 --tasks rendezvous --seeds 0 1

For each paper task and seed, ``train.py --task T --rm learnt --seed S --steps N`` runs with
this checkout and with REV (a git worktree, as ``train_throughput.py``), the same command
line on both sides, two runs at a time (``--jobs``). Reported per task: each side's
``first_team_success_step`` (``summary.json``: the first evaluation with team success 1.0)
for every seed, their median and range, and the final team success. A speed-up that keeps
learning intact has this code's median within the baseline's range over the same seeds.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from train_throughput import worktree

ROOT = Path(__file__).resolve().parents[1]
STEPS = {"rendezvous": 30_000, "three-buttons": 40_000}


def run(tree: Path, task: str, seed: int, steps: int, out: Path) -> dict:
    argv = ["--task", task, "--rm", "learnt", "--seed", str(seed), "--steps", str(steps),
            "--rerun", "off", "--no-progress", "--out", str(out)]
    env = {**os.environ, "PYTHONPATH": str(tree)}
    proc = subprocess.run([sys.executable, str(tree / "train.py"), *argv], cwd=tree, env=env,
                          capture_output=True, text=True, timeout=7200)
    if proc.returncode != 0:
        raise SystemExit(f"{tree}: train.py {' '.join(argv)} failed:\n{proc.stderr[-2000:]}")
    return json.loads((out / "summary.json").read_text())


def spread(xs: list[int | None]) -> str:
    got = [x for x in xs if x is not None]
    if not got:
        return "never"
    return f"median {statistics.median(got):,.0f} (range {min(got):,}-{max(got):,})"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--baseline", metavar="REV", required=True)
    p.add_argument("--tasks", nargs="+", default=list(STEPS), choices=list(STEPS))
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    p.add_argument("--jobs", type=int, default=2)
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        trees = {"this": ROOT, "baseline": worktree(args.baseline, Path(tmp))}
        jobs = [(side, task, seed) for task in args.tasks for seed in args.seeds
                for side in trees]
        try:
            with ThreadPoolExecutor(args.jobs) as pool:
                done = list(pool.map(lambda j: run(
                    trees[j[0]], j[1], j[2], STEPS[j[1]],
                    Path(tmp) / f"{j[1]}-{j[0]}-{j[2]}"), jobs))
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force",
                            str(trees["baseline"])], check=False)
    got = dict(zip(jobs, done, strict=True))
    print(f"\n--rm learnt, seeds {args.seeds}: first_team_success_step (steps per agent)\n")
    print("| task | side | per seed | steps to first team success | final team success |")
    print("|---|---|---|---|---|")
    for task in args.tasks:
        for side in trees:
            rows = [got[side, task, s] for s in args.seeds]
            first = [r["first_team_success_step"] for r in rows]
            final = [r["final_team_success"] for r in rows]
            name = "this code" if side == "this" else f"baseline {args.baseline}"
            print(f"| {task} | {name} | {', '.join('-' if x is None else f'{x:,}' for x in first)}"
                  f" | {spread(first)} | {', '.join(f'{x:.1f}' for x in final)} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
