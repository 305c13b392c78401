"""Scaling: larger generated maps and teams, the same training.

    python -m deeprm.experiments scale                        # the benchmark: 7 maps
    python -m deeprm.experiments scale --maps rendezvous-25x4 --modes learnt --steps 100000
    python -m deeprm.experiments scale --table-only           # scale.md of what exists

The benchmark (the defaults): on every map, learnt RMs with the deep learner on ``--seeds``
(0 1 2), and on ``--baseline-seeds`` (0) provided RMs, no RM (``none``) and the tabular
learner with learnt RMs (``tabular``, the exact reference: Q-tables over cell x u).
Each map uses ``deeprm.presets.PRESETS[name]`` where one exists (every map of the default
sweep has one). Otherwise (e.g. ``three-buttons-30``) the budget is scaled to the map:
steps = 100,000 per 100 cells, episode and evaluation cap 4 x cells (at most 5,000, at
least 1,000), and epsilon decays over 40% of the steps. ``--steps`` replaces the budget and
scales ``eps_decay`` by the same factor. Writes ``{out}/scale.md``: env steps and wall-clock
to team success and to *held* team success (1.0 in at least 9 of the last 10 evaluations,
the last one included; held from the evaluation after which no 10 in a row miss more:
``report.held_from``), final steps to goal against the structured
oracle's optimum, inducer seconds.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from deeprm.config import Config
from deeprm.experiments import report
from deeprm.experiments.runner import Job, add_common_args, parse_overrides, run_grid
from deeprm.presets import PRESETS, task_config

MAPS = ["rendezvous-10", "three-buttons-25", "three-buttons-50", "rendezvous-25x2",
        "rendezvous-25x4", "rendezvous-25x10", "rendezvous-50x10"]
MODES = ("learnt", "provided", "none", "tabular")
# a row's RM mode and learner: "tabular" is learnt RMs with the tabular learner
ROWS = {"learnt": ("learnt", "deep"), "provided": ("provided", "deep"),
        "none": ("none", "deep"), "global": ("global", "deep"),
        "tabular": ("learnt", "tabular")}
LABELS = {"tabular": "learnt (tabular)"}
RUN_FIELDS = ("task", "rm", "agent", "seed", "out", "resume", "progress", "overwrite")


def base_config(name: str) -> Config:
    """The preset of ``name``, or a Config with a budget scaled to the map (module doc)."""
    if name in PRESETS:
        return task_config(name)
    from deeprm.envs.named import get_map

    m = get_map(name)
    cells = m.height * m.width
    if cells <= 100:
        return Config(task=name)
    steps = round(1_000 * cells, -4)
    cap = min(5_000, max(1_000, 4 * cells))
    return Config.make(task=name, steps=steps, max_steps=cap, eval_max_steps=cap,
                       eps_decay=int(0.4 * steps))


def scale_overrides(name: str, steps: int | None = None) -> dict:
    """Config fields of ``name``'s base config that differ from the defaults."""
    cfg, default = base_config(name), Config()
    if steps is not None:
        cfg = cfg.replace(steps=steps, eps_decay=max(
            1, round(cfg.learner.eps_decay * steps / cfg.run.steps)))
    mine, defaults = cfg.flat(), default.flat()
    return {k: v for k, v in mine.items() if k not in RUN_FIELDS and v != defaults[k]}


def row_seeds(mode: str, seeds: list[int], baseline_seeds: list[int] | None) -> list[int]:
    """The seeds of a row: ``seeds`` for learnt RMs (deep), ``baseline_seeds`` (when given)
    for the other rows."""
    return seeds if mode == "learnt" or baseline_seeds is None else baseline_seeds


def row_jobs(name: str, mode: str, seeds: list[int], overrides: dict | None = None) -> list[Job]:
    rm, agent = ROWS[mode]
    overrides = dict(overrides or {})
    if agent == "tabular":  # its QRM updates online, one step at a time
        overrides["n_step"] = 1
    return [Job(name, rm, seed, agent=agent, overrides=overrides) for seed in seeds]


def scale_jobs(maps: list[str], modes: list[str], seeds: list[int], steps: int | None = None,
               overrides: dict | None = None,
               baseline_seeds: list[int] | None = None) -> list[Job]:
    return [job for name in maps for mode in modes
            for job in row_jobs(name, mode, row_seeds(mode, seeds, baseline_seeds),
                                {**scale_overrides(name, steps), **(overrides or {})})]


def scale_table(out: Path, maps: list[str], modes: list[str], seeds: list[int],
                baseline_seeds: list[int] | None = None, note: str = "") -> str:
    from deeprm.envs.named import get_map

    seeds_line = (f"Learnt RMs (deep): seeds {seeds}; other rows: seeds {baseline_seeds}"
                  if baseline_seeds is not None else f"Seeds {seeds}")
    lines = ["# Scaling: results", "",
             f"{seeds_line}; medians over seeds; optimum: structured oracle (exact); "
             "held: 1.0 in at least 9 of the last 10 evaluations, the last one included."
             + (f" {note}" if note else ""), "",
             "| map | size | agents | RM | budget | seeds solved | env steps to success 1.0 "
             "| wall-clock to it | team steps then (optimum) | seeds held | env steps to held "
             "| wall-clock to held | final success | final steps to goal (x optimum) | RM states "
             "| inducer s | train steps/s |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for name in maps:
        m = get_map(name)
        for mode in modes:
            dirs = [j.run_dir(out)
                    for j in row_jobs(name, mode, row_seeds(mode, seeds, baseline_seeds))]
            s = report.group_stats([d for d in dirs if (d / "metrics.jsonl").exists()])
            if s is None:
                continue
            f = report.fmt
            lines.append(
                f"| {name} | {m.height}x{m.width} | {m.n_agents} | {LABELS.get(mode, mode)} "
                f"| {f(_budget(dirs), ',')} | {s['solved']}/{s['runs']} "
                f"| {f(s['first_step'], ',.0f')} | {f(s['first_wall'], '.0f', ' s')} "
                f"| {f(s['first_team_steps'], '.1f')} ({report.optimum(name) or '?'}) "
                f"| {s['held']}/{s['runs']} | {f(s['held_step'], ',.0f')} "
                f"| {f(s['held_wall'], '.0f', ' s')} | {s['final_success']:.2f} "
                f"| {f(s['final_steps'], '.1f')}"
                f"{_ratio(s['final_steps'], report.optimum(name), s['final_success'])} "
                f"| {report.states(s['rm_states'])} | {f(s['inducer_s'], '.2f')} "
                f"| {f(s['steps_per_s'], ',.0f')} |")
    return "\n".join(lines) + "\n"


def _ratio(steps: float | None, best: int | None, success: float) -> str:
    """`` (1.04x)``: final steps against the optimum, where every seed ended at 1.0."""
    return "" if steps is None or not best or success < 1.0 else f" ({steps / best:.2f}x)"


def _budget(dirs: list[Path]) -> int | None:
    for d in dirs:
        if (d / "config.json").exists():
            return Config.load(d / "config.json").run.steps
    return None


def add_parser(sub: argparse._SubParsersAction) -> None:
    ap = sub.add_parser("scale", help="larger maps and teams: steps and time to success",
                        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_common_args(ap, "runs/scale")
    ap.add_argument("--maps", nargs="+", default=MAPS)
    ap.add_argument("--modes", nargs="+", default=list(MODES), choices=list(ROWS),
                    help="rows: learnt, provided, none, global (deep) and tabular "
                         "(learnt RMs, the tabular learner)")
    ap.add_argument("--baseline-seeds", nargs="+", type=int, default=[0],
                    help="the seeds of every row but learnt (default: 0)")
    ap.add_argument("--note", default="", help="a line for the table (e.g. the machine)")
    ap.add_argument("--table-only", action="store_true", help="only write scale.md")
    ap.set_defaults(func=main)


def main(a: argparse.Namespace) -> int:
    seeds = a.seeds if a.seeds is not None else [0, 1, 2]
    out = Path(a.out)
    if not a.table_only:
        run_grid(scale_jobs(a.maps, a.modes, seeds, a.steps, parse_overrides(a.set),
                            a.baseline_seeds), out, a.backend, a.jobs)
    out.mkdir(parents=True, exist_ok=True)
    (out / "scale.md").write_text(scale_table(out, a.maps, a.modes, seeds, a.baseline_seeds,
                                              a.note))
    print(f"wrote {out / 'scale.md'}")
    return 0
