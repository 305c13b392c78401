"""Team evaluation as in the paper: all agents act greedily together in the team env.

Each agent observes its own position and tracks its own RM state from the team label
restricted to its propositions (its local labelling function); once its RM is in uA its
sub-task is done and it stays put (action ``none``). An episode succeeds (team reward 1)
when the team env reports the task complete; ``team_steps`` is the step at which that
happened, or the cap for failed episodes. Runs ``episodes`` episodes as one batch.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import torch

from deeprm.envs.compiled import FastTeam
from deeprm.envs.dynamics import make_dynamics
from deeprm.envs.grid import DONE, NONE
from deeprm.envs.layout import GridMap
from deeprm.rm.team_tensor import TeamRM
from deeprm.rm.tensor import TensorRM, bits_to_label
from deeprm.training.team_learners import TeamLearner


@dataclass
class EvalResult:
    team_success: float  # mean team reward over the episodes
    team_steps: float  # mean steps to goal, capped
    successes: list[bool]
    steps: list[int]
    positions: list[list[list[int]]] | None = None  # first episode: [t][agent] = (row, col)
    rm_states: list[list[int]] | None = None  # first episode: [t][agent] = u index
    flags: list[list[bool]] | None = None  # first episode: [t] = the team env's flags
    labels: list[list[str]] | None = None  # first episode: [t] = team label (t=0: empty)
    flag_names: tuple[str, ...] = ()


class LocalLabels:
    """Each agent's local label ``[N, B]`` (a bitmask over its RM's alphabet) from the team
    label ``[B]`` (over the team's propositions): agent i's local labelling function, for
    all agents in one op. A ``done`` letter that the team env does not label is the team
    env's own end (the ``--rm none`` RM)."""

    def __init__(self, team: tuple[str, ...], rms: Sequence[TensorRM],
                 device: torch.device) -> None:
        k = max(len(r.alphabet) for r in rms)
        pos = [[team.index(p) if p in team else (len(team) if p == DONE else -1)
                for p in r.alphabet] + [-1] * (k - len(r.alphabet)) for r in rms]
        self._pos = torch.tensor(pos, device=device)[:, None, :]  # [N, 1, K]
        self._done = len(team)
        self._weights = (1 << torch.arange(k, device=device))

    def __call__(self, label: torch.Tensor, done: torch.Tensor) -> torch.Tensor:
        full = label | (done.long() << self._done)  # [B]: the done bit after the team's
        bits = (full[None, :, None] >> self._pos.clamp(min=0)) & 1
        return ((bits * (self._pos >= 0)) * self._weights).sum(-1)  # [N, B]


@torch.no_grad()
def evaluate_team(gridmap: GridMap, learner: TeamLearner, rms: Sequence[TensorRM], *,
                  episodes: int, max_steps: int, seed: int, labelling: str, slip: float,
                  device: torch.device, record: bool = False) -> EvalResult:
    """``learner.greedy(obs [N, B, 2], u [N, B]) -> actions [N, B]`` (the team learner:
    agent i acts on its own slice); ``rms[i]`` is agent i's RM over its local propositions.
    ``record`` keeps the first episode's positions and RM states (for playback).

    The team's dynamics are stepped directly (``FastTeam``, what ``TeamGridEnv`` steps,
    with the same random stream for the same seed): an evaluation is a loop of up to
    ``max_steps`` small steps, where a TorchRL env's dispatch would be most of the cost."""
    dyn = FastTeam(make_dynamics(gridmap, None, slip=slip, labelling=labelling,
                                 device=device))
    team, g = dyn.propositions, dyn.grid
    obs_of_cell = g.positions(torch.arange(g.height * g.width, device=device))
    rng = torch.Generator(device=device).manual_seed(int(seed))
    no_coin = torch.ones(episodes, device=device)  # no simulated teammates here
    # each agent's RM tracked on its local labels, without touching the team's end: all
    # agents' RMs as one padded table
    team_rm, local = TeamRM(rms, device=device), LocalLabels(tuple(team), rms, device)
    cells, flags_t = dyn.initial(episodes)
    n = cells.shape[1]
    u = team_rm.u0[None, :].expand(episodes, -1).clone()  # [episodes, agents]
    done = torch.zeros(episodes, dtype=torch.bool, device=device)
    steps = torch.full((episodes,), max_steps, dtype=torch.long, device=device)
    positions, rm_states, flags, labels = [], [], [], []

    def keep(obs: torch.Tensor, lab: list[str]) -> None:
        positions.append(obs[0].tolist())
        rm_states.append(u[0].tolist())
        flags.append(flags_t[0].tolist())
        labels.append(lab)

    obs = obs_of_cell[cells]  # [episodes, agents, 2]
    if record:
        keep(obs, [])
    for t in range(1, max_steps + 1):
        actions = learner.greedy(obs.transpose(0, 1), u.T).T
        final = team_rm.final(u.T).T
        actions = torch.where(final, torch.full_like(actions, NONE), actions)
        u_slip = torch.rand((episodes, n), generator=rng, device=device)
        out = dyn.step(cells, flags_t, actions, u_slip, no_coin)
        cells, flags_t, label = out.cells, out.flags, out.label
        obs = obs_of_cell[cells]
        u = team_rm.step(u.T, local(label, out.done))[0].T
        finished = out.done & ~done
        steps = torch.where(finished, torch.full_like(steps, t), steps)
        done |= finished
        if record and (not bool(done[0]) or bool(finished[0])):
            keep(obs, sorted(bits_to_label(int(label[0]), team)))
        if bool(done.all()):
            break
    succ = done.tolist()
    if not record:
        return EvalResult(float(done.float().mean()), float(steps.float().mean()), succ,
                          steps.tolist())
    return EvalResult(float(done.float().mean()), float(steps.float().mean()), succ,
                      steps.tolist(), positions, rm_states, flags, labels,
                      tuple(dyn.flag_names))
