"""Algorithm 1 for the whole team, one iteration at a time, in a constant number of ops.

One iteration (``step``) steps every agent's ``n_envs`` isolated envs once:

1. act: epsilon-greedy (or Boltzmann) on Q_i(s, u_t, .) for all agents in one forward;
2. step all envs (:class:`~deeprm.envs.isolated_team.IsolatedTeam`) and all RMs
   (:class:`~deeprm.envs.team_tracker.TeamRMTracker`: u_{t+1} = delta_u(u_t, L), traces
   extended);
3. hand the ``[N, n_envs]`` labelled transitions to the team learner, which relabels
   them for every RM state (QRM) and takes its gradient steps;
4. only for the envs whose episode ended (goal, counterexample or timeout) or the agents
   whose RM is relearnt, per-agent Python: :class:`~deeprm.training.agent.AgentRun` adds
   the trace to the agent's examples and decides whether LearnRM runs; on a new RM the
   agent's Q-function is reset alone (``InitializeQ``) and its running envs' RM states
   are recomputed from their traces.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict

from deeprm.config import Config
from deeprm.envs.isolated_team import IsolatedTeam
from deeprm.envs.layout import GridMap
from deeprm.envs.team_tracker import TeamRMTracker
from deeprm.rm import RewardMachine
from deeprm.training.agent import AgentRun
from deeprm.training.team_learners import make_team_learner


class Team:
    """Every agent's isolated envs, RM tracking, examples and Q-learning."""

    def __init__(self, cfg: Config, gridmap: GridMap, rms: list[RewardMachine], *,
                 learn: bool, device: torch.device, seed: int) -> None:
        self.cfg, self.device = cfg, device
        e = cfg.env
        self.envs = IsolatedTeam(gridmap, e.n_envs, device=device, max_steps=e.max_steps,
                                 slip=e.slip, sync_prob=e.sync_prob, labelling=e.labelling,
                                 seed=seed)
        self.tracker = TeamRMTracker(rms, self.envs.propositions, e.n_envs, device)
        g = self.envs.grid
        self.learner = make_team_learner(cfg.agent, cfg.learner, g.height, g.width,
                                         self.tracker.trms, device, seed + 7919,
                                         iterations=cfg.run.steps // e.n_envs)
        self.agents = [AgentRun(cfg, gridmap, i, rm, learn=learn,
                                propositions=self.envs.propositions[i])
                       for i, rm in enumerate(rms)]
        self.learn = learn
        self.steps = 0

    def step(self) -> float | None:
        """One iteration (module docstring); the learner's loss (None before learning)."""
        cfg, envs, tracker = self.cfg, self.envs, self.tracker
        obs, u = envs.observation, tracker.u
        eps = (torch.tensor([a.epsilon(self.steps) for a in self.agents], device=self.device)
               if cfg.agent == "deep" else None)  # the tabular agent explores by Boltzmann
        action = self.learner.act(obs, u, eps)
        out = envs.step(action)
        term = out.terminated  # the env's own end of the sub-task
        u_next, _ = tracker.step(tracker.with_done(out.label, term))
        final = tracker.team.final(u_next)
        counter = final & ~term
        ended = term | out.truncated | counter
        relabel = tracker.with_done(out.cf_label if cfg.learner.teammate_coins else out.label,
                                    term)
        batch = TensorDict._new_unsafe(
            {"observation": obs, "action": action, "label": relabel, "terminated": term,
             "done": ended, "next": TensorDict._new_unsafe(
                 {"observation": out.observation}, batch_size=ended.shape)},
            batch_size=ended.shape)
        self.steps += envs.n_envs
        loss = self.learner.observe(batch, self.steps)
        relearn = [a.pending for a in self.agents]
        if ended.any():
            for i, env in ended.nonzero().tolist():
                relearn[i] |= self.agents[i].end_episode(
                    tracker.trace(i, env), bool(term[i, env]), bool(final[i, env]),
                    bool(counter[i, env]))
            envs.reset(ended)
            tracker.reset(ended)  # u0, empty traces
        if self.learn:
            for i in (i for i, r in enumerate(relearn) if r):
                new = self.agents[i].relearn()
                if new is not None:
                    self.set_rm(i, *new)
        return loss

    def set_rm(self, i: int, rm: RewardMachine, seconds: float = 0.0) -> None:
        """Agent ``i`` switches to ``rm``: its Q-function is reset (or warm-started) and its
        running envs' RM states recomputed; an env whose trace ``rm`` already accepts is an
        incomplete example, reset, and the RM is relearnt at the next step."""
        agent = self.agents[i]
        survivors = agent.switch(rm, self.steps, seconds)
        self.tracker.set_rm(i, rm)
        self.learner.reset(i, self.tracker.trms[i], survivors)
        stale = self.tracker.team.final(self.tracker.u)[i]  # accepted, the task not done
        if stale.any():
            for env in stale.nonzero()[:, 0].tolist():
                agent.examples.add_incomplete(self.tracker.trace(i, env))
            mask = torch.zeros_like(self.tracker.u, dtype=torch.bool)
            mask[i] = stale
            self.envs.reset(mask)
            self.tracker.reset(mask)
            agent.pending = True

    # -- checkpoints -----------------------------------------------------------------------
    def state_dict(self) -> dict:
        return {"agents": [a.state_dict() for a in self.agents], "steps": self.steps,
                "envs": self.envs.state_dict(), "tracker": self.tracker.state(),
                "learner": self.learner.state_dict()}

    def load_state_dict(self, state: dict) -> None:
        for i, (a, s) in enumerate(zip(self.agents, state["agents"], strict=True)):
            a.load_state_dict(s)
            self.tracker.set_rm(i, a.rm)
            self.learner.reset(i, self.tracker.trms[i])
        self.learner.load_state_dict(state["learner"])
        self.tracker.load_state(state["tracker"])
        self.envs.load_state_dict(state["envs"])
        self.steps = state["steps"]
