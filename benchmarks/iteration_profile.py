"""Where one training iteration's time goes, this code against a baseline commit.

    python benchmarks/iteration_profile.py --baseline d0cd128
    python benchmarks/iteration_profile.py --tasks rendezvous-10 --iterations 500

For each task, ``Run.iterate`` (one iteration: every agent's ``n_envs`` transitions and its
gradient step, ``--rm provided --agent deep``, the default settings, eager) runs ``--iterations``
times under cProfile in a fresh interpreter, with this checkout and with REV (a git
worktree), after 300 warm-up iterations. The cumulative time of the functions that make
each part of an iteration is summed, per iteration:

* acting (the Q-networks' forward for the actions and exploration),
* replay (storing the transitions and sampling a batch),
* loss forward (QRM's targets for every RM state and the TD error),
* backward, optimizer (Adam and gradient clipping),
* env and RM stepping and the rest of the iteration (what remains).

cProfile slows Python-heavy code more than tensor ops, so the parts are best read as
shares; the table prints milliseconds per iteration under the profiler and the share.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from train_throughput import worktree

ROOT = Path(__file__).resolve().parents[1]
PARTS = {  # part -> (file suffix, function name) pairs, both code versions
    "acting": [("training/qlearners.py", "act"), ("training/team_learners.py", "act")],
    "replay": [("replay_buffers/replay_buffers/tensordict.py", "extend"),
               ("replay_buffers/replay_buffers/tensordict.py", "sample"),
               ("training/team_replay.py", "extend"), ("training/team_replay.py", "sample")],
    "loss forward": [("modules/qrm.py", "forward"), ("modules/team_qrm.py", "forward")],
    "backward": [("torch/_tensor.py", "backward")],
    "optimizer": [("torch/optim/adam.py", "step"), ("nn/utils/clip_grad.py", "clip_grad_norm_"),
                  ("modules/batched_adam.py", "step"),
                  ("modules/batched_adam.py", "clip_grad_norm_per_agent")],
}
CHILD = """
import cProfile, json, pstats, sys, tempfile
from pathlib import Path
import torch
from deeprm.config import Config
from deeprm.training.run import Run
torch.set_num_threads(1)
task, k, parts = sys.argv[1], int(sys.argv[2]), json.loads(sys.argv[3])
eager = {"compile": "off"} if "compile" in Config().flat() else {}  # the baseline has none
run = Run(Config.make(task=task, rm="provided", agent="deep", **eager), Path(tempfile.mkdtemp()))
for _ in range(300):
    run.iterate()
prof = cProfile.Profile()
prof.enable()
for _ in range(k):
    run.iterate()
prof.disable()
stats = pstats.Stats(prof).stats
total = sum(v[3] for (f, _, name), v in stats.items() if name == "iterate" and
            f.endswith("training/run.py"))
out = {"total": 1e3 * total / k}
for part, keys in parts.items():
    out[part] = sum(v[3] for (f, _, name), v in stats.items()
                    if any(f.endswith(s) and name == n for s, n in keys)) * 1e3 / k
print(json.dumps(out))
"""


def profile(tree: Path, task: str, iterations: int) -> dict:
    env = {**os.environ, "PYTHONPATH": str(tree)}
    proc = subprocess.run([sys.executable, "-c", CHILD, task, str(iterations),
                           json.dumps(PARTS)], cwd=tree, env=env, capture_output=True,
                          text=True, timeout=3600)
    if proc.returncode != 0:
        raise SystemExit(f"{tree}: profiling {task} failed:\n{proc.stderr[-2000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--baseline", metavar="REV")
    p.add_argument("--tasks", nargs="+", default=["rendezvous", "rendezvous-10"])
    p.add_argument("--iterations", type=int, default=1000)
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        trees = {"this code": ROOT}
        if args.baseline:
            trees[f"baseline {args.baseline}"] = worktree(args.baseline, Path(tmp))
        try:
            got = {(task, side): profile(tree, task, args.iterations)
                   for task in args.tasks for side, tree in trees.items()}
        finally:
            if args.baseline:
                subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force",
                                str(trees[f"baseline {args.baseline}"])], check=False)
    cols = [*PARTS, "env, RM and the rest"]
    print(f"\nms per iteration under cProfile (share), {args.iterations} iterations after "
          "300 warm-up, --rm provided --agent deep\n")
    print("| task | code | iteration | " + " | ".join(cols) + " |")
    print("|" + "---|" * (len(cols) + 3))
    for (task, side), r in got.items():
        rest = r["total"] - sum(r[c] for c in PARTS)
        cells = [f"{r[c]:.2f} ({r[c] / r['total']:.0%})" for c in PARTS]
        cells.append(f"{rest:.2f} ({rest / r['total']:.0%})")
        print(f"| {task} | {side} | {r['total']:.2f} | " + " | ".join(cells) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
