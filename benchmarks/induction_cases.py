"""The induction benchmark's cases (``benchmarks/induction.py``, whose docstring lists
them): the local and global RMs of both tasks, from episodes and from label walks, and
random minimal RMs of 4-12 states from 500 label walks each."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from deeprm.envs.collect import collect_isolated, collect_team
from deeprm.envs.named import get_map
from deeprm.induction.synthetic import random_rm, rm_walk_traces
from deeprm.induction.traces import TraceSet
from deeprm.rm import RewardMachine, task_rms

RANDOM_PROPS = {4: 6, 6: 7, 8: 8, 10: 9, 12: 10}  # random RMs: propositions per size
GLOBAL_WALK_BIAS = 0.35  # the global RMs need 6+ events in order: steer the walks harder


@dataclass
class Case:
    """One induction problem: the truth and how to make its traces (``episodes`` of them)."""

    name: str
    truth: RewardMachine
    episodes: int
    make: Callable[[], TraceSet]


def cases(quick: bool, seeds: int | None = None) -> list[Case]:
    """The benchmark's cases; ``seeds`` random RMs per size (default: 1 with ``quick``,
    else 2)."""
    iso, team, walks = (100, 2000, 1000) if quick else (300, 10000, 3000)
    out, walk_cases = [], []
    for task, map_name, n, prefix in (("three-buttons", "three-buttons", 3, "tb"),
                                      ("rendezvous", "rendezvous", 2, "rv")):
        m = get_map(map_name)
        glob, local = task_rms(task, n)
        for i, rm in enumerate(local):
            out.append(Case(f"{prefix}-a{i + 1}", rm, iso,
                            lambda m=m, i=i: collect_isolated(m, i, iso, seed=0)))
            walk_cases.append(Case(f"{prefix}-a{i + 1}-walk", rm, 500,
                                   lambda rm=rm, i=i: rm_walk_traces(rm, 500, seed=i)))
        out.append(Case(f"{prefix}-global", glob, team,
                        lambda m=m: collect_team(m, team, seed=0)))
        walk_cases.append(Case(f"{prefix}-global-walk", glob, walks, lambda rm=glob: (
            rm_walk_traces(rm, walks, p_goal_bias=GLOBAL_WALK_BIAS, seed=0))))
    sizes = (4, 6, 8) if quick else (4, 6, 8, 10, 12)
    for size in sizes:
        for seed in range(seeds or (1 if quick else 2)):
            rm = random_rm(size, RANDOM_PROPS[size], seed)
            out.append(Case(f"rand-{size}-s{seed}", rm, 500,
                            lambda rm=rm, seed=seed: rm_walk_traces(rm, 500, seed=seed)))
    if quick:
        walk_cases = [c for c in walk_cases if c.name.endswith("global-walk")]
    return out + walk_cases
