"""The paper's experiments: ThreeButtons (Fig. 4) and Rendezvous (Fig. 6).

    python -m deeprm.experiments paper                    # 2 tasks x 3 modes x 5 seeds + global
    python -m deeprm.experiments paper --seeds 0 1 --jobs 2 --backend ray
    python -m deeprm.experiments paper --plot-only        # figures and table of what exists

Budgets (env transitions per agent): rendezvous 40,000, three-buttons 50,000, evaluated every
2,000; everything else is the Config default. The global-RM attempt (``--rm global``) runs
for seed 0 only. Writes ``{out}/figures/fig4-three-buttons.{png,pdf}``,
``fig6-rendezvous.{png,pdf}``, ``{out}/figures/rms/`` (seed 0's final learnt RM of each agent
next to the paper's) and ``{out}/results.md``.
"""

from __future__ import annotations

import argparse
import datetime
import json
import time
from pathlib import Path

from deeprm.experiments import figures, report
from deeprm.experiments.runner import Job, add_common_args, parse_overrides, run_grid

TASKS = {"three-buttons": 50_000, "rendezvous": 40_000}
FIGURES = {"three-buttons": ("fig4-three-buttons", "Fig. 4: ThreeButtons"),
           "rendezvous": ("fig6-rendezvous", "Fig. 6: Rendezvous")}
MODES = ("provided", "learnt", "none")
EVAL_EVERY = 2_000
SEEDS = [0, 1, 2, 3, 4]
SWEEPS = "sweeps.jsonl"


def paper_jobs(tasks: list[str], modes: list[str], seeds: list[int], steps: int | None = None,
               overrides: dict | None = None, global_seed: int | None = 0) -> list[Job]:
    """The grid: task x mode x seed, then the global attempt of each task (one seed)."""
    jobs = []
    for task in tasks:
        extra = {"steps": steps or TASKS.get(task, 100_000), "eval_every": EVAL_EVERY,
                 **(overrides or {})}
        jobs += [Job(task, mode, seed, overrides=extra) for mode in modes for seed in seeds]
        if global_seed is not None:
            jobs.append(Job(task, "global", global_seed, overrides=extra))
    return jobs


def run_dirs(out: Path, task: str, mode: str, seeds: list[int]) -> list[Path]:
    dirs = [Job(task, mode, s).run_dir(out) for s in seeds]
    return [d for d in dirs if (d / "metrics.jsonl").exists()]


def make_figures(out: Path, tasks: list[str], modes: list[str], seeds: list[int]) -> list[Path]:
    """The learning-curve figure of each task and the RM drawings; returns the files."""
    from deeprm.envs.named import get_map
    from deeprm.rm.library import task_rms

    written = []
    for task in tasks:
        curves = {}
        for mode in [*modes, "global"]:
            loaded = figures.load_curves(run_dirs(out, task, mode, seeds))
            if loaded is not None:
                curves[mode] = loaded
        stem, title = FIGURES.get(task, (task, task))
        if curves:
            path = out / "figures" / f"{stem}.png"
            figures.plot_task(curves, title, path, report.optimum(task))
            written += [path, path.with_suffix(".pdf")]
        m = get_map(task)
        _, paper_rms = task_rms(m.task, m.n_agents)
        learnt_dir = Job(task, "learnt", seeds[0]).run_dir(out)
        for i, paper_rm in enumerate(paper_rms, 1):
            written += figures.write_rm_pair(figures.final_rm_path(learnt_dir, i), paper_rm,
                                             f"{task}-agent{i}", out / "figures" / "rms")
    return written


def results_table(out: Path, tasks: list[str], modes: list[str], seeds: list[int]) -> str:
    """The markdown of ``results.md``."""
    lines = ["| task | RM | seeds solved | env steps to success 1.0 | wall-clock to it | final "
             "success | final steps to goal (optimum) | RM states | inducer calls / s | "
             "train steps/s |", "|---|---|---|---|---|---|---|---|---|---|"]
    total_wall, n_runs = 0.0, 0
    for task in tasks:
        for mode in [*modes, "global"]:
            mode_seeds = seeds if mode != "global" else seeds[:1] or [0]
            for d in (Job(task, mode, seed).run_dir(out) for seed in mode_seeds):
                if (err := report.failure(d)) is not None:
                    lines.append(f"| {task} | {mode} | failed: {d.name}: "
                                 f"{err.replace('|', '/')} (see its train.log) |")
            s = report.group_stats(run_dirs(out, task, mode, mode_seeds))
            if s is None:
                continue
            total_wall, n_runs = total_wall + s["wall_s"], n_runs + s["runs"]
            unfinished = s["runs"] - s["finished"]
            f = report.fmt
            lines.append(
                f"| {task} | {mode} | {s['solved']}/{s['runs']}"
                f"{f' ({unfinished} unfinished)' if unfinished else ''} "
                f"| {f(s['first_step'], ',.0f')} | {f(s['first_wall'], '.0f', ' s')} "
                f"| {s['final_success']:.2f} | {f(s['final_steps'], '.1f')} "
                f"({report.optimum(task) or '?'}) | {report.states(s['rm_states'])} "
                f"| {f(s['inducer_calls'], 'g')} / {f(s['inducer_s'], '.2f', ' s')} "
                f"| {f(s['steps_per_s'], ',.0f')} |")
    sweeps = report.read_jsonl(out / SWEEPS)
    elapsed = sum(r["elapsed_s"] for r in sweeps)
    head = [
        "# Paper experiments: results", "",
        f"Seeds {seeds}; global RM: seed {seeds[0] if seeds else 0}. Medians over seeds; "
        "wall-clock per run from timing.jsonl (resumed sessions added up); RM states per "
        "agent; inducer figures per run, summed over agents; steps are env transitions "
        "per agent.", "",
        f"Total wall-clock: {total_wall:,.0f} s summed over the {n_runs} runs' training; "
        + (f"{elapsed:,.0f} s elapsed over {len(sweeps)} invocation(s) of this sweep "
           f"(last: {sweeps[-1]['elapsed_s']:,.0f} s, {sweeps[-1]['jobs']} jobs "
           f"on {sweeps[-1]['backend']})." if sweeps else
           "sweep elapsed time unknown (runs made outside `deeprm.experiments`)."), ""]
    figs = [f"![{task}](figures/{FIGURES.get(task, (task,))[0]}.png)" for task in tasks
            if (out / "figures" / f"{FIGURES.get(task, (task,))[0]}.png").exists()]
    return "\n".join([*head, *lines, "", *figs]) + "\n"


def add_parser(sub: argparse._SubParsersAction) -> None:
    ap = sub.add_parser("paper", help="the paper's Figs. 4 and 6 and a results table",
                        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_common_args(ap, "runs/paper")
    ap.add_argument("--tasks", nargs="+", default=list(TASKS), choices=list(TASKS))
    ap.add_argument("--modes", nargs="+", default=list(MODES), choices=list(MODES))
    ap.add_argument("--no-global", action="store_true", help="skip the global-RM attempt")
    ap.add_argument("--plot-only", action="store_true", help="only figures and results.md")
    ap.set_defaults(func=main)


def main(a: argparse.Namespace) -> int:
    seeds = a.seeds if a.seeds is not None else SEEDS
    out = Path(a.out)
    if not a.plot_only:
        jobs = paper_jobs(a.tasks, a.modes, seeds, a.steps, parse_overrides(a.set),
                          None if a.no_global else seeds[0])
        t0 = time.perf_counter()
        results = run_grid(jobs, out, a.backend, a.jobs)
        row = {"command": "paper", "elapsed_s": round(time.perf_counter() - t0, 1),
               "jobs": len(jobs), "backend": a.backend,
               "ran": sum(r.status not in ("skipped", "failed") for r in results),
               "failed": sum(r.status == "failed" for r in results),
               "at": datetime.datetime.now().isoformat(timespec="seconds")}
        with open(out / SWEEPS, "a") as f:
            f.write(json.dumps(row) + "\n")
    files = make_figures(out, a.tasks, a.modes, seeds)
    (out / "results.md").write_text(results_table(out, a.tasks, a.modes, seeds))
    print(f"wrote {out / 'results.md'} and {len(files)} figure files under {out / 'figures'}")
    return 0
