"""Each mode's starting RMs (``--rm learnt | provided | none | global``).

* learnt: the paper's InitializeRM, {u0, uA} without edges; Algorithm 1 learns from there.
* provided: the paper's hand-made local RMs (:func:`deeprm.rm.library.task_rms`).
* none: the ordinary RM ``u0 -done-> uA`` over the agent's propositions and ``done``, the
  env's own sub-task flag (:mod:`deeprm.envs.rm_transform`): plain decentralised
  Q-learning without RM structure.
* global: random team episodes in the team env -> one global RM over the team propositions
  (same inducer) -> projected onto each agent, then trained as provided. If no team goal
  trace is seen, the RMs stay trivial (no reward ever), and the run says so.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import torch
from tensordict import TensorDictBase

from deeprm.config import Config
from deeprm.envs.collect import run_episodes
from deeprm.envs.grid import DONE, N_ACTIONS
from deeprm.envs.layout import GridMap
from deeprm.envs.team_env import TeamGridEnv
from deeprm.induction.inducer import Inducer
from deeprm.induction.result import CallStats, count_line
from deeprm.rm import RewardMachine, RMError, project
from deeprm.rm.library import task_rms
from deeprm.rm.machine import Edge
from deeprm.tasks import local_propositions

SHOW_COUNT_S = 1.0  # --rm global prints each state count that took this long, as settled


@dataclass
class InitialRMs:
    rms: list[RewardMachine]
    learn: bool = False
    global_rm: RewardMachine | None = None
    notes: list[str] = field(default_factory=list)
    info: dict = field(default_factory=dict)


def initial_rms(cfg: Config, gridmap: GridMap) -> InitialRMs:
    n = gridmap.n_agents
    props = [local_propositions(gridmap.task, n, i) for i in range(n)]
    trivial = [RewardMachine.trivial(p) for p in props]
    if cfg.rm == "learnt":
        return InitialRMs(trivial, learn=True)
    if cfg.rm == "none":
        return InitialRMs([no_rm(p) for p in props])
    if cfg.rm == "provided":
        return InitialRMs(list(task_rms(gridmap.task, n)[1]))
    return _global(cfg, gridmap, props, trivial)


def no_rm(propositions: tuple[str, ...]) -> RewardMachine:
    """The no-RM baseline's RM: ``u0 -done-> uA``, uA exactly when the sub-task is done."""
    return RewardMachine.single_edge((*propositions, DONE), Edge("u0", "uA", (DONE,)))


def _global(cfg: Config, gridmap: GridMap, props: list[tuple[str, ...]],
            trivial: list[RewardMachine]) -> InitialRMs:
    batch = min(256, cfg.induction.global_episodes)
    env = TeamGridEnv(gridmap, batch_size=batch, max_steps=cfg.env.max_steps,
                      labelling=cfg.env.labelling, slip=cfg.env.slip, seed=cfg.run.seed + 104729)
    gen = torch.Generator().manual_seed(cfg.run.seed)

    def policy(td: TensorDictBase) -> torch.Tensor:
        return torch.randint(0, N_ACTIONS, (batch, gridmap.n_agents), generator=gen)

    traces = run_episodes(env, cfg.induction.global_episodes, policy, ("agents", "action"))
    info = {"team_episodes": cfg.induction.global_episodes, "team_goal_traces": len(traces.goal),
            "team_traces": len(traces)}
    if not traces.goal:
        note = (f"--rm global: no team goal trace in {cfg.induction.global_episodes} random team "
                f"episodes, so no global RM can be learnt; the agents keep trivial RMs "
                f"(never rewarded)")
        return InitialRMs(trivial, notes=[note], info=info)
    print(f"--rm global: learning one RM over {len(traces.propositions)} team propositions "
          f"from {len(traces.goal)} goal and {len(traces.incomplete)} incomplete team traces",
          flush=True)
    result = Inducer(traces.propositions, timeout=cfg.induction.induction_timeout,
                     max_states=64).learn(traces, on_count=_settled)
    info |= {"inducer_seconds": result.seconds, "inducer_status": result.status}
    g = result.rm
    if g is None:
        note = f"--rm global: {result.message}; the agents keep trivial RMs"
        return InitialRMs(trivial, notes=[note], info=info)
    info["global_states"] = g.n_states
    learnt = (f"--rm global: learnt a {g.n_states}-state global RM from {len(traces.goal)} "
              f"team goal traces in {result.seconds:.1f} s")
    try:
        local = [project(g, p) for p in props]
    except RMError as err:  # e.g. a projection whose u0 is uA, or a non-event RM
        info["projection_error"] = str(err)
        return InitialRMs(trivial, global_rm=g, info=info, notes=[
            f"{learnt}, which cannot be projected onto the agents ({err}); they keep "
            f"trivial RMs"])
    return InitialRMs(local, global_rm=g, notes=[f"{learnt}, projected onto each agent"],
                      info=info)


def _settled(call: CallStats) -> None:
    """The global RM's state counts as the inducer's CLI prints them (the slow ones only:
    the paper's tasks settle every count within milliseconds, larger teams may not)."""
    if call.seconds >= SHOW_COUNT_S:
        print(f"--rm global:{count_line(call)}", flush=True)
