"""``train.py --rm global``'s starting RMs (``deeprm.training.initial``): one RM learnt from
random team episodes, its progress printed, and projected onto each agent."""

from __future__ import annotations

import re

import torch

from deeprm.envs.collect import run_episodes
from deeprm.envs.grid import N_ACTIONS
from deeprm.envs.named import get_map
from deeprm.envs.team_env import TeamGridEnv
from deeprm.induction.traces import misfits
from deeprm.presets import task_config
from deeprm.rm import project
from deeprm.tasks import local_propositions
from deeprm.training import initial


def fresh_team_traces(gridmap, cfg, episodes: int, seed: int):
    """Random team episodes the global RM has never seen (another seed than its own), in
    the env the run learnt it in (``cfg``'s labelling and slip)."""
    env = TeamGridEnv(gridmap, batch_size=64, max_steps=cfg.env.max_steps,
                      labelling=cfg.env.labelling, slip=cfg.env.slip, seed=seed)
    gen = torch.Generator().manual_seed(seed)
    return run_episodes(env, episodes, lambda td: torch.randint(
        0, N_ACTIONS, (64, gridmap.n_agents), generator=gen), ("agents", "action"))


def test_global_rm_learnt_printed_and_projected(monkeypatch, capsys):
    monkeypatch.setattr(initial, "SHOW_COUNT_S", 0.0)  # print every state count
    gridmap = get_map("rendezvous")
    cfg = task_config("rendezvous", rm="global")
    init = initial.initial_rms(cfg, gridmap)
    out = capsys.readouterr().out
    g = init.global_rm
    assert g is not None and "projection_error" not in init.info, init.notes
    # fits fresh team episodes: uA exactly where the team reached its goal
    fresh = fresh_team_traces(gridmap, cfg, 300, seed=7)
    assert fresh.goal, "no fresh team goal trace to check against"
    assert misfits(g, fresh) == ([], [])
    # each agent trains on the projection of that one RM
    props = [local_propositions("rendezvous", 2, i) for i in range(2)]
    assert init.rms == [project(g, p) for p in props]
    assert init.info["global_states"] == g.n_states
    assert init.notes == [f"--rm global: learnt a {g.n_states}-state global RM from "
                          f"{init.info['team_goal_traces']} team goal traces in "
                          f"{init.info['inducer_seconds']:.1f} s, projected onto each agent"]
    # progress: the traces announced first, then every state count tried, in order
    lines = out.splitlines()
    assert re.match(rf"--rm global: learning one RM over {len(g.propositions)} team "
                    rf"propositions from {init.info['team_goal_traces']} goal and \d+ "
                    r"incomplete team traces$", lines[0]), lines[0]
    counts = [re.match(r"--rm global:\s+(\d+) states: (\w+)", line) for line in lines[1:]]
    assert counts and all(counts), lines
    tried = [(int(m[1]), m[2]) for m in counts]
    assert tried == [(n, "unsat") for n in range(2, g.n_states)] + [(g.n_states, "sat")]


def test_global_rm_that_cannot_be_projected_keeps_trivial_rms(capsys):
    """ThreeButtons' random team episodes give ``u0 -g-> uA`` (docs/benchmarks.md): A2's and A3's
    projections would start in uA. The run keeps trivial RMs and says why; its one state
    count took milliseconds, so no count line is printed."""
    assert initial.SHOW_COUNT_S >= 1.0
    gridmap = get_map("three-buttons")
    init = initial.initial_rms(task_config("three-buttons", rm="global",
                                           global_episodes=600), gridmap)
    g = init.global_rm
    assert g is not None and g.n_states == 2
    assert [(e.src, e.dst, e.formula) for e in g.edges] == [(g.u0, g.uA, ("g",))]
    assert all(rm.n_states == 2 and not rm.edges for rm in init.rms)
    assert "cannot be projected onto the agents" in init.notes[0]
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 1 and lines[0].startswith("--rm global: learning one RM over 8 team")


def test_global_mode_without_a_team_goal_keeps_trivial_rms(capsys):
    gridmap = get_map("three-buttons")
    cfg = task_config("three-buttons", rm="global", global_episodes=2, max_steps=3)
    init = initial.initial_rms(cfg, gridmap)
    assert init.global_rm is None and all(rm.n_states == 2 for rm in init.rms)
    assert "no team goal trace in 2 random team episodes" in init.notes[0]
    assert "learning one RM" not in capsys.readouterr().out
