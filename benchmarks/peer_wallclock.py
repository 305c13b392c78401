"""Wall-clock to a solved team, against the original tabular code of Neary et al. (2021).

    python benchmarks/peer_wallclock.py --peer-dir PATH/rm-cooperative-marl
    python benchmarks/peer_wallclock.py --peer-dir PATH --tasks rendezvous --seeds 0 1 2

``--peer-dir`` is a checkout of ``cyrusneary/rm-cooperative-marl``; it is never copied into
this repository, and without it the script says so and exits. The peer's DQPRM (provided
RMs, isolated envs, tabular Q) runs unchanged, in a fresh interpreter: its
``buttons_config`` / ``rendezvous_config`` and ``run_multi_agent_experiment`` are
imported from its ``src/``; only its step budget (``tester.total_steps``) and the seeds of
Python's and numpy's random streams are set from outside. Its test episodes are parsed from
what it prints ("Reward of R achieved in K steps. Current step: S").

Ours: ``train.py --rm provided`` with the tabular and the deep agent, evaluated every 1,000
steps (the peer's test frequency) with ``--eval-max-steps 30``.

The criterion is the same on both sides: **the first evaluation whose episodes all succeed
within 30 team steps** (the peer: its one test episode; ours: all 10 greedy episodes).
Reported per (task, side): median over seeds of the steps per agent and the wall-clock
seconds to it, start-up included (the peer: from launching its interpreter; ours: from
launching train.py), and the transitions per agent per second of the whole run.
"""

from __future__ import annotations

import argparse
import json
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CAP = 30  # team steps within which every evaluation episode must succeed
PEER_LINE = re.compile(r"Reward of (\S+) achieved in (\d+) steps\. Current step: (\d+)")
PEER_DRIVER = """
import random, sys
import numpy as np
task, agents, steps, seed = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
random.seed(seed)
np.random.seed(seed)
from experiments.dqprm import run_multi_agent_experiment
if task == "three-buttons":
    from buttons_config import buttons_config as config
else:
    from rendezvous_config import rendezvous_config as config
tester = config(1, agents)
tester.total_steps = steps
run_multi_agent_experiment(tester, agents, 1, show_print=True)
print("PEER-DONE", tester.current_step, flush=True)
"""
AGENTS = {"three-buttons": 3, "rendezvous": 2}


def run_peer(peer: Path, task: str, steps: int, seed: int) -> dict:
    """The peer's run: steps and seconds to the criterion, transitions per second."""
    t0 = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-u", "-c", PEER_DRIVER, task,
                             str(AGENTS[task]), str(steps), str(seed)],
                            cwd=peer / "src", stdout=subprocess.PIPE, text=True)
    hit, total = None, None
    for line in proc.stdout:
        m = PEER_LINE.search(line)
        if m and hit is None and float(m[1]) >= 1 and int(m[2]) <= CAP:
            hit = (int(m[3]), time.perf_counter() - t0)
        if line.startswith("PEER-DONE"):
            total = int(line.split()[1])
    wall = time.perf_counter() - t0
    if proc.wait() != 0 or total is None:
        raise RuntimeError(f"the peer's {task} run (seed {seed}) failed")
    return {"step": hit and hit[0], "seconds": hit and hit[1], "per_s": total / wall}


def run_ours(agent: str, task: str, steps: int, seed: int, tmp: Path) -> dict:
    out = tmp / f"{task}-{agent}-{seed}"
    t0 = time.perf_counter()
    subprocess.run([sys.executable, str(ROOT / "train.py"), "--task", task, "--rm", "provided",
                    "--agent", agent, "--steps", str(steps), "--seed", str(seed),
                    "--eval-every", "1000", "--eval-max-steps", str(CAP), "--no-progress",
                    "--rerun", "off", "--out", str(out), "--overwrite"],
                   check=True, stdout=subprocess.DEVNULL, cwd=ROOT)
    wall = time.perf_counter() - t0
    rows = [json.loads(x) for x in (out / "metrics.jsonl").read_text().splitlines()]
    timing = {r["step"]: r for r in map(json.loads, (out / "timing.jsonl").read_text()
                                        .splitlines())}
    last = timing[max(timing)]
    start_up = wall - last["wall_s"]  # launch to the first training step (and the end)
    hit = next((r["step"] for r in rows if r["team_success"] >= 1.0), None)
    return {"step": hit, "seconds": None if hit is None else start_up + timing[hit]["wall_s"],
            "per_s": last["steps_per_s"]}


def median(xs: list) -> float | None:
    xs = [x for x in xs if x is not None]
    return statistics.median(xs) if xs else None


def fmt(x: float | None, spec: str) -> str:
    return "-" if x is None else format(x, spec)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--peer-dir", type=Path, default=None,
                    help="a checkout of cyrusneary/rm-cooperative-marl")
    ap.add_argument("--tasks", nargs="+", default=["three-buttons", "rendezvous"],
                    choices=sorted(AGENTS))
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--steps", type=int, default=30_000,
                    help="step budget per agent of every run (both sides)")
    ap.add_argument("--sides", nargs="+", default=["peer", "tabular", "deep"],
                    choices=["peer", "tabular", "deep"])
    args = ap.parse_args(argv)
    sides = list(args.sides)
    if "peer" in sides and (args.peer_dir is None or not (args.peer_dir / "src").is_dir()):
        print("no peer checkout given (--peer-dir PATH/rm-cooperative-marl, holding src/): "
              "the peer's column is skipped")
        sides.remove("peer")
    results: dict[tuple[str, str], list[dict]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for task in args.tasks:
            for seed in args.seeds:
                for side in sides:
                    r = (run_peer(args.peer_dir, task, args.steps, seed) if side == "peer"
                         else run_ours(side, task, args.steps, seed, Path(tmp)))
                    results.setdefault((task, side), []).append(r)
                    print(f"{task} {side} seed {seed}: step {r['step']}, "
                          f"{fmt(r['seconds'], '.1f')} s, {r['per_s']:,.0f} steps/s",
                          flush=True)
    print(f"\nfirst evaluation whose episodes all succeed within {CAP} team steps; "
          f"median over seeds {args.seeds}; budget {args.steps:,} steps per agent\n")
    print("| task | learner | solved | steps to it | seconds to it (start-up included) "
          "| transitions/agent/s |")
    print("|---|---|---|---|---|---|")
    names = {"peer": "peer (Neary et al., tabular)", "tabular": "deeprm tabular",
             "deep": "deeprm deep"}
    for (task, side), rs in results.items():
        solved = sum(r["step"] is not None for r in rs)
        print(f"| {task} | {names[side]} | {solved}/{len(rs)} | "
              f"{fmt(median([r['step'] for r in rs]), ',.0f')} | "
              f"{fmt(median([r['seconds'] for r in rs]), '.1f')} | "
              f"{median([r['per_s'] for r in rs]):,.0f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
