"""Learning checks (marked slow): teams reach team success, learnt RMs match the paper's.

"Equivalent" for learnt RMs means: on fresh episodes of the agent's isolated env, the learnt
RM and the paper's hand-made RM classify every trace and every prefix alike (goal or not).
Minimal RMs learnt from the observed env traces alone can be smaller than the paper's (in
ThreeButtons every agent's last event only happens at its goal, so 2 states fit); the
necessary-events hypothesis (deeprm/induction/necessary.py; "all" in the three-buttons
preset) brings the paper's structure back, which is checked structurally there.
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import pytest
import torch

from deeprm.envs.collect import run_episodes
from deeprm.envs.isolated_env import IsolatedGridEnv
from deeprm.envs.named import get_map
from deeprm.presets import task_config
from deeprm.rm import equivalent, load
from deeprm.rm.library import task_rms
from deeprm.training.run import train

pytestmark = pytest.mark.slow


def run(tmp_path: Path, task: str, rm: str, steps: int, **kw) -> list[dict]:
    """Train as ``train.py --task TASK`` does (from the task's preset)."""
    cfg = task_config(task, rm=rm, steps=steps, seed=0, out=tmp_path / f"{task}-{rm}",
                      eval_every=2000, progress=False, **kw)
    out = train(cfg)
    return [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]


def final_rms(run_dir: Path, n: int):
    out = []
    for i in range(1, n + 1):
        files = sorted((run_dir / "rms" / f"agent{i}").glob("rm*-step*.json"),
                       key=lambda p: int(p.stem.split("-")[0][2:]))
        out.append(load(files[-1]))
    return out


def env_traces(task: str, agent: int, episodes: int = 300):
    m = get_map(task)
    env = IsolatedGridEnv(m, agent, batch_size=64, max_steps=200, labelling="physical", seed=5)
    gen = torch.Generator().manual_seed(agent)
    return run_episodes(env, episodes, lambda td: torch.randint(0, 5, (64,), generator=gen))


def assert_equivalent_on_env_traces(task: str, learnt, n: int) -> None:
    paper = task_rms(task, n)[1]
    for i in range(n):
        traces = env_traces(task, i)
        assert traces.goal, "the check needs goal traces"
        for outcome, t in traces:
            want = outcome == "goal"
            assert paper[i].accepts(t) == want  # the paper's RM is right on env traces
            assert learnt[i].accepts(t) == want, f"agent {i + 1}: {learnt[i]} on {t}"


def test_rendezvous_learnt_and_provided_solve_it_none_does_not(tmp_path):
    learnt = run(tmp_path, "rendezvous", "learnt", 40_000)
    assert max(r["team_success"] for r in learnt) == 1.0
    assert learnt[-1]["team_success"] >= 0.9 and learnt[-1]["team_steps"] <= 20
    assert_equivalent_on_env_traces("rendezvous", final_rms(tmp_path / "rendezvous-learnt", 2),
                                    2)
    provided = run(tmp_path, "rendezvous", "provided", 20_000)
    assert provided[-1]["team_success"] >= 0.9
    none = run(tmp_path, "rendezvous", "none", 40_000)
    assert max(r["team_success"] for r in none) == 0.0  # the paper's finding


def test_three_buttons_provided_and_learnt_solve_it_and_learnt_rms_are_right(tmp_path):
    provided = run(tmp_path, "three-buttons", "provided", 40_000)
    assert max(r["team_success"] for r in provided) == 1.0
    assert provided[-1]["team_success"] >= 0.9
    learnt = run(tmp_path, "three-buttons", "learnt", 30_000)
    assert max(r["team_success"] for r in learnt) == 1.0
    assert learnt[-1]["team_success"] >= 0.9 and learnt[-1]["team_steps"] <= 22
    rms = final_rms(tmp_path / "three-buttons-learnt", 3)
    assert_equivalent_on_env_traces("three-buttons", rms, 3)
    # the preset's necessary events ("all"): the paper's RMs; A2 and A3 without the
    # "leaves the red button" back edge, which no goal needs (the paper's Fig. 5 for A2)
    paper = task_rms("three-buttons", 3)[1]
    assert equivalent(rms[0], paper[0], labels="events")[0]
    for i in (1, 2):
        assert not equivalent(rms[i], paper[i], labels="events")[0]
        assert equivalent(rms[i], without_back_edges(paper[i]), labels="events")[0]
    assert [rm.n_states for rm in rms] == [4, 5, 4]


def without_back_edges(rm):
    return replace(rm, edges=tuple(e for e in rm.edges
                                   if not {"a2lr", "a3lr"} & set(e.positives)))


def test_tabular_agrees_with_deep_on_rendezvous(tmp_path):
    """The tabular agent solves Rendezvous in as few team steps as the deep one; its greedy
    evaluations flip between success and failure (alpha 0.8 on-line updates), so what is
    asserted is that it succeeds in most evaluations from its first success on."""
    tab = run(tmp_path, "rendezvous", "provided", 20_000, agent="tabular", n_envs=1)
    first = next(k for k, r in enumerate(tab) if r["team_success"] >= 1.0)
    assert min(r["team_steps"] for r in tab[first:]) <= 25
    after = [r["team_success"] >= 0.9 for r in tab[first:]]
    assert sum(after) > len(after) / 2


def test_n_step_qrm_learns_with_learnt_rms(tmp_path):
    """--n-step 3 (every RM state relabelled along 3 labels) still solves Rendezvous with
    RMs learnt on the way, and holds it."""
    nstep = run(tmp_path, "rendezvous", "learnt", 30_000, n_step=3)
    assert max(r["team_success"] for r in nstep) == 1.0
    assert nstep[-1]["team_success"] >= 0.9 and nstep[-1]["team_steps"] <= 20


def test_a_25x25_map_is_held(tmp_path):
    """rendezvous-25x2's preset (learnt RMs, Polyak target updates, 600k steps) holds team
    success: 1.0 in at least 9 of the last 10 evaluations, the last one included, near the
    optimum (38 team steps)."""
    from deeprm.experiments.report import held_from

    cfg = task_config("rendezvous-25x2", rm="learnt", seed=0, out=tmp_path / "run",
                      progress=False, rerun="off")
    rows = [json.loads(x) for x in (train(cfg) / "metrics.jsonl").read_text().splitlines()]
    assert held_from(rows) is not None, [r["team_success"] for r in rows]
    assert rows[-1]["team_steps"] <= 1.15 * 38
