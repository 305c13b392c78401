"""Training throughput: transitions per agent per second, this code against a baseline commit.

    python benchmarks/train_throughput.py --baseline 8df302b
    python benchmarks/train_throughput.py --sizes 10 --agents 2 3 --repeat 2 --steps 2000

For each map size (10, 25, 50) and team size (2 and 10 agents: Rendezvous; 3: ThreeButtons)
the script trains ``--rm provided --agent deep`` for ``--steps`` transitions per agent through
``train.py`` (a fresh interpreter each time, so start-up is not timed: ``timing.jsonl``'s
``steps_per_s`` counts from the first step), with this checkout and, given ``--baseline
REV``, with REV checked out in a temporary git worktree. The two take turns, ``--repeat``
times each, and the best of each is kept (a shared machine only ever slows a run down).
Gradient steps per second per agent follow: one per agent per iteration of ``n_envs``
transitions. Both sides run the same command line, so the same hyperparameters.

Prints a markdown table: map, agents, transitions per agent per second (this code, with
``--compiled`` this code under ``--compile on``, the baseline, their ratios) and gradient
steps per second per agent. Rates are those of each run's second half (from its midpoint
evaluation), so start-up and a compile are not counted.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MAPS = {  # (size, agents) -> map name
    (10, 2): "rendezvous", (10, 3): "three-buttons", (10, 10): "rendezvous-10",
    (25, 2): "rendezvous-25x2", (25, 3): "three-buttons-25", (25, 10): "rendezvous-25x10",
    (50, 2): "rendezvous-50x2", (50, 3): "three-buttons-50", (50, 10): "rendezvous-50x10",
}
N_ENVS = 4  # the default n_envs: one gradient step per agent every 4 transitions


def timed_run(tree: Path, task: str, steps: int, out: Path, extra: tuple[str, ...] = ()
              ) -> dict:
    """Train ``task`` with the code in ``tree`` (``extra`` flags appended); the rate of
    its second half (``steps_per_s``: transitions per agent per second from the midpoint
    evaluation to the end, so that neither start-up nor a compile is counted) and of the
    whole run (``overall``), checking which deeprm it imported (to be sure the baseline
    ran the baseline's code)."""
    argv = ["--task", task, "--rm", "provided", "--agent", "deep", "--steps", str(steps),
            "--eval-every", str(steps // 2), "--eval-episodes", "1", "--eval-max-steps", "10",
            "--learning-starts", "100", "--n-envs", str(N_ENVS), "--rerun", "off",
            "--no-progress", "--out", str(out), *extra]
    code = ("import sys, runpy; sys.path.insert(0, sys.argv[1]); import deeprm; "
            "print('deeprm from', deeprm.__file__, file=sys.stderr); "
            "sys.argv = [sys.argv[1] + '/train.py', *sys.argv[2:]]; "
            "runpy.run_path(sys.argv[0], run_name='__main__')")
    env = {**os.environ, "PYTHONPATH": str(tree)}
    proc = subprocess.run([sys.executable, "-c", code, str(tree), *argv], cwd=tree, env=env,
                          capture_output=True, text=True, timeout=3600)
    if proc.returncode != 0:
        raise SystemExit(f"{tree}: train.py {' '.join(argv)} failed:\n{proc.stderr[-2000:]}")
    origin = next(line for line in proc.stderr.splitlines() if line.startswith("deeprm from"))
    if not origin.split(" ", 2)[2].startswith(str(tree)):
        raise SystemExit(f"{tree}: imported another deeprm ({origin})")
    rows = [json.loads(x) for x in (out / "timing.jsonl").read_text().splitlines() if x]
    half, end = rows[0], rows[-1]
    return {"steps_per_s": (end["step"] - half["step"]) / (end["wall_s"] - half["wall_s"]),
            "overall": end["steps_per_s"]}


def worktree(rev: str, where: Path) -> Path:
    path = where / f"baseline-{rev}"
    subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", "-q", str(path),
                    rev], check=True)
    return path


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--baseline", metavar="REV", help="a commit to compare with (git worktree)")
    p.add_argument("--sizes", type=int, nargs="+", default=[10, 25, 50], choices=[10, 25, 50])
    p.add_argument("--agents", type=int, nargs="+", default=[2, 3, 10], choices=[2, 3, 10])
    p.add_argument("--steps", type=int, default=4_000, help="transitions per agent per run")
    p.add_argument("--repeat", type=int, default=3, help="timings per side (best kept)")
    p.add_argument("--compiled", action="store_true",
                   help="also time this code with --compile on (a column of its own)")
    args = p.parse_args(argv)
    if args.steps < 500 or args.repeat < 1:
        p.error("--steps must be >= 500 and --repeat >= 1")
    with tempfile.TemporaryDirectory() as tmp:
        tmp_path = Path(tmp)
        trees: dict[str, tuple[Path, tuple[str, ...]]] = {"this": (ROOT, ())}
        if args.compiled:
            trees["compiled"] = (ROOT, ("--compile", "on"))
        if args.baseline:
            trees["baseline"] = (worktree(args.baseline, tmp_path), ())
        best: dict[tuple, dict] = {}
        try:
            for size in args.sizes:
                for n in args.agents:
                    task = MAPS[size, n]
                    for r in range(args.repeat):
                        for side, (tree, extra) in trees.items():
                            row = timed_run(tree, task, args.steps,
                                            tmp_path / f"{task}-{side}-{r}", extra)
                            key = (task, side)
                            if key not in best or row["steps_per_s"] > best[key]["steps_per_s"]:
                                best[key] = row
                            print(f"{task} {side} run {r + 1}: {row['steps_per_s']:,.1f} "
                                  "transitions/agent/s", file=sys.stderr, flush=True)
        finally:
            if "baseline" in trees:
                subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force",
                                str(trees["baseline"][0])], check=False)
    print(f"\n{args.steps:,} transitions per agent per run, the rate of its second half, "
          f"best of {args.repeat}, n_envs {N_ENVS}, --rm provided --agent deep\n")
    sides = [s for s in ("this", "compiled", "baseline") if s in trees]
    names = {"this": "this code", "compiled": "--compile on", "baseline": "baseline"}
    head = ["map", "agents", *(f"{names[s]}: transitions/agent/s" for s in sides)]
    head += [f"{names[s]} / baseline" for s in sides if s != "baseline" and args.baseline]
    head.append("gradient steps/s per agent (this code)")
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for size in args.sizes:
        for n in args.agents:
            task = MAPS[size, n]
            rate = {s: best[task, s]["steps_per_s"] for s in sides}
            cells = [task, str(n), *(f"{rate[s]:,.0f}" for s in sides)]
            if args.baseline:
                cells += [f"{rate[s] / rate['baseline']:.2f}x" for s in sides
                          if s != "baseline"]
            cells.append(f"{rate['this'] / N_ENVS:,.0f}")
            print("| " + " | ".join(cells) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
