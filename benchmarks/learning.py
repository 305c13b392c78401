"""Learning benchmark: task x RM mode x seeds, through the same ``train`` as train.py.

    python benchmarks/learning.py                      # both paper tasks, 3 modes, 5 seeds
    python benchmarks/learning.py --tasks rendezvous --modes learnt --seeds 0 1 --jobs 2
    python benchmarks/learning.py --report runs/bench  # re-print the table of finished runs
    python benchmarks/learning.py --set qnet=per-state --tag per-state   # a design variant

Per (task, mode): how many seeds reached team success 1.0; median env steps (per agent)
and wall-clock to the first evaluation with team success 1.0; median final greedy steps to
goal against the BFS optimum; inducer calls and seconds per run; training steps/s. Runs
are independent run directories under ``--out`` and resumable: a finished run is reused.
Prints a markdown table (docs/benchmarks.md's).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from deeprm.config import Config  # noqa: E402
from deeprm.presets import task_config  # noqa: E402

STEPS = {"rendezvous": 40_000, "three-buttons": 50_000}
OPTIMUM = {"rendezvous": 16, "three-buttons": 17, "rendezvous-10": 21}


def run_name(task: str, mode: str, agent: str, seed: int, tag: str = "") -> str:
    return f"{task}-{mode}-{agent}{'-' + tag if tag else ''}-s{seed}"


def parse_sets(items: list[str]) -> dict:
    """``key=value`` overrides of Config fields, typed like the field's default."""
    defaults, out = Config().flat(), {}
    for item in items:
        key, _, value = item.partition("=")
        key = key.replace("-", "_")
        if key not in defaults:
            raise SystemExit(f"--set: Config has no setting {key!r}")
        kind = type(defaults[key])
        out[key] = value.lower() in ("1", "true", "yes") if kind is bool else kind(value)
    return out


def one(args: tuple) -> str:
    task, mode, seed, steps, agent, out, tag, sets = args
    run_dir = Path(out) / run_name(task, mode, agent, seed, tag)
    if (run_dir / "summary.json").exists():
        return str(run_dir)
    from deeprm.training.run import train

    cfg = task_config(task, rm=mode, agent=agent, seed=seed, steps=steps, out=run_dir,
                      progress=False, eval_every=2_000, n_envs=1 if agent == "tabular" else 4,
                      **sets)
    resume = (run_dir / "checkpoint.pt").exists()
    train(Config.make(resume=run_dir, progress=False) if resume else cfg)
    return str(run_dir)


def _jsonl(path: Path) -> list[dict]:
    return [json.loads(x) for x in path.read_text().splitlines()] if path.exists() else []


def summarise(run_dirs: list[Path]) -> dict:
    firsts, walls, finals, calls, ind_s, rates = [], [], [], [], [], []
    for d in run_dirs:
        rows, timing = _jsonl(d / "metrics.jsonl"), _jsonl(d / "timing.jsonl")
        wall_at = {r["step"]: r["wall_s"] for r in timing}
        first = next((r["step"] for r in rows if r["team_success"] >= 1.0), None)
        if first is not None:
            firsts.append(first)
            walls.append(wall_at.get(first, float("nan")))
        if rows:
            finals.append(rows[-1]["team_steps"])
            calls.append(sum(rows[-1]["inducer_calls"]))
        if timing:
            ind_s.append(sum(timing[-1]["inducer_seconds"]))
            rates.append(timing[-1]["steps_per_s"])
    med = statistics.median
    return {"runs": len(run_dirs), "solved": len(firsts),
            "first_step": med(firsts) if firsts else None,
            "first_wall": med(walls) if walls else None,
            "final_steps": med(finals) if finals else None,
            "inducer_calls": med(calls) if calls else None,
            "inducer_s": med(ind_s) if ind_s else None,
            "steps_per_s": med(rates) if rates else None}


def table(out: Path, tasks: list[str], modes: list[str], seeds: list[int], agent: str,
          tag: str = "") -> str:
    lines = ["| task | RM | solved | env steps to success 1.0 | wall-clock to it | final "
             "steps to goal (optimum) | inducer calls / s | train steps/s |",
             "|---|---|---|---|---|---|---|---|"]

    def f(x: float | None, fmt: str) -> str:
        return "-" if x is None else format(x, fmt)

    for task in tasks:
        for mode in modes:
            dirs = [out / run_name(task, mode, agent, s, tag) for s in seeds]
            dirs = [d for d in dirs if (d / "metrics.jsonl").exists()]
            if not dirs:
                continue
            s = summarise(dirs)
            lines.append(
                f"| {task} | {mode}{' ' + tag if tag else ''} | {s['solved']}/{s['runs']} "
                f"| {f(s['first_step'], ',.0f')} "
                f"| {f(s['first_wall'], '.0f')} s | {f(s['final_steps'], '.1f')} "
                f"({OPTIMUM.get(task, '?')}) | {f(s['inducer_calls'], '.0f')} / "
                f"{f(s['inducer_s'], '.2f')} | {f(s['steps_per_s'], ',.0f')} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--tasks", nargs="+", default=["rendezvous", "three-buttons"])
    ap.add_argument("--modes", nargs="+", default=["learnt", "provided", "none"])
    ap.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2, 3, 4])
    ap.add_argument("--agent", default="deep", choices=["deep", "tabular"])
    ap.add_argument("--steps", type=int, default=None, help="override the per-task budget")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", type=Path, default=Path("runs/bench"))
    ap.add_argument("--report", type=Path, default=None, help="only print the table")
    ap.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE",
                    help="Config overrides for every run (e.g. qnet=per-state)")
    ap.add_argument("--tag", default="", help="run-name suffix for a variant")
    a = ap.parse_args(argv)
    if a.report is None:
        sets = parse_sets(a.set)
        jobs = [(t, m, s, a.steps or STEPS.get(t, 100_000), a.agent, str(a.out), a.tag, sets)
                for t in a.tasks for m in a.modes for s in a.seeds]
        with ProcessPoolExecutor(a.jobs) as pool:
            for k, done in enumerate(pool.map(one, jobs), 1):
                print(f"[{k}/{len(jobs)}] {done}", flush=True)
    print(table(a.report or a.out, a.tasks, a.modes, a.seeds, a.agent, a.tag))
    return 0


if __name__ == "__main__":
    sys.exit(main())
