"""Named presets: a :class:`~deeprm.config.Config` per task or map, tuned where measured.

``train.py --preset NAME`` starts from ``PRESETS[NAME]``; ``--task NAME`` starts from the
task's preset when there is one (:func:`task_config`); flags override either.
"""

from __future__ import annotations

from pathlib import Path

from deeprm.config import Config

# Named presets: defaults per task; every field can still be overridden on the command line.
PRESETS: dict[str, Config] = {
    "rendezvous": Config.make(task="rendezvous"),
    # measured (docs/training.md): with every event treated as possibly necessary the agents
    # learn the paper's RMs (A2 and A3 without their back edges) and reach team success at
    # 8k-10k transitions; "shared" gives smaller RMs, equivalent on the env's traces only.
    "three-buttons": Config.make(task="three-buttons", necessary_events="all"),
    # Polyak target updates (tau 0.005) on every larger map: measured with learnt RMs,
    # seeds 0-2, against hard copies every 100 gradient steps (docs/decisions.md): seeds
    # that hold team success, rendezvous-10 3/3 (hard copies 0/3), rendezvous-25x2 2/3
    # (0/3), rendezvous-25x4 1/3 (0/3); three-buttons-50 seed 0 held from 1.58M
    "rendezvous-10": Config.make(task="rendezvous-10", steps=300_000, tau=0.005),
    # Large ThreeButtons maps: gamma near 1 (on 50x50 gamma 0.9 puts A1's values at yellow
    # near 0.9^70 ~ 6e-4, below the net's error), a replay as large as the budget (A1's rare
    # goal episodes left a 100k one too soon) and, on 50x50, --eps-restart (a late relearn
    # had reset Q with epsilon at its floor) and n-step QRM targets (5 on 25x25, 10 on
    # 50x50), where one-step QRM never reached team success on 50x50 in 2M
    # (docs/benchmarks.md).
    "three-buttons-25": Config.make(task="three-buttons-25", steps=500_000, max_steps=2_500,
                               eval_max_steps=2_500, eps_decay=200_000, gamma=0.95,
                               buffer_size=500_000, eval_every=10_000, n_step=5),
    "three-buttons-50": Config.make(task="three-buttons-50", steps=3_000_000, max_steps=5_000,
                               eval_max_steps=5_000, eps_decay=500_000, n_envs=32,
                               gamma=0.99, buffer_size=3_000_000, eval_every=20_000,
                               eps_restart=True, n_step=10, tau=0.005),
    "rendezvous-25x2": Config.make(task="rendezvous-25x2", steps=600_000, n_envs=16, gamma=0.95,
                              max_steps=2_500, eval_max_steps=2_500, eps_decay=60_000,
                              eval_every=20_000, tau=0.005),
    "rendezvous-25x4": Config.make(task="rendezvous-25x4", steps=600_000, n_envs=16, gamma=0.95,
                              max_steps=2_500, eval_max_steps=2_500, eps_decay=60_000,
                              eval_every=20_000, tau=0.005),
    "rendezvous-25x10": Config.make(task="rendezvous-25x10", steps=600_000, n_envs=16, gamma=0.95,
                               max_steps=2_500, eval_max_steps=2_500, eps_decay=90_000,
                               eval_every=20_000, tau=0.005),
    # 50x50 with 10 agents: each agent's first goal trace comes from a random walk (to W,
    # staying for the coin, on to a goal up to 43 cells away: about 1 in 100 episodes of
    # 5,000 steps), so exploration is long (eps_decay 1M) and nothing is dropped (a 2M
    # replay); 10-step targets and progress shaping (a reward for each RM edge towards uA)
    # carry the rare goals back to W
    "rendezvous-50x10": Config.make(task="rendezvous-50x10", steps=2_000_000, n_envs=16,
                               gamma=0.99, max_steps=5_000, eval_max_steps=5_000,
                               eps_decay=1_000_000, eval_every=20_000, tau=0.005,
                               buffer_size=2_000_000, n_step=10, shaping=True,
                               shaping_potential="progress"),
    "demo": Config.make(task="rendezvous", steps=30_000, out=Path("runs/demo")),
}


def task_config(task: str, **fields: object) -> Config:
    """What ``--task NAME`` means: the task's preset where one is named ``task`` (otherwise
    the defaults), with ``fields`` replaced."""
    base = PRESETS.get(task)
    if base is None or base.task != task:
        base = Config.make(task=task)
    return base.replace(**fields)


def preset_summary(cfg: Config) -> str:
    """What a preset sets beyond the defaults, e.g. ``task=three-buttons,
    necessary_events=all`` (``train.py``'s subcommand help)."""
    mine, defaults = cfg.flat(), Config().flat()
    return ", ".join(f"{k}={v}" for k, v in mine.items() if v != defaults[k])
