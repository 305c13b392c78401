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
from tensordict import TensorDictBase
from torchrl.envs import Compose, TransformedEnv

from deeprm.envs.grid import NONE
from deeprm.envs.layout import GridMap
from deeprm.envs.rm_transform import RewardMachineTransform
from deeprm.envs.team_env import TeamGridEnv
from deeprm.rm.tensor import TensorRM, bits_to_label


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


@torch.no_grad()
def evaluate_team(gridmap: GridMap, learners: Sequence, rms: Sequence[TensorRM], *,
                  episodes: int, max_steps: int, seed: int, labelling: str, slip: float,
                  device: torch.device, record: bool = False) -> EvalResult:
    """``learners[i].greedy(obs [B, 2], u [B]) -> actions [B]``; ``rms[i]`` is agent i's RM
    over its local propositions. ``record`` keeps the first episode's positions and RM
    states (for playback)."""
    base = TeamGridEnv(gridmap, batch_size=episodes, device=device, max_steps=max_steps,
                       labelling=labelling, slip=slip, seed=seed)
    team = base.propositions
    # each agent's RM tracked on the team label (its local labelling: the RM ignores the
    # others' propositions), without touching the team env's reward or end
    trackers = [RewardMachineTransform(rm.rm, team, rm_state_key=f"rm_state_{i}",
                                       counterexample_key=f"rm_counterexample_{i}",
                                       rewards=False, terminates=False)
                for i, rm in enumerate(rms)]
    env = TransformedEnv(base, Compose(*trackers))
    views = [t.tensor_rm for t in trackers]
    n = base.n_agents
    td = env.reset()

    def states() -> torch.Tensor:
        return torch.stack([t.rm_state for t in trackers], 1)  # [episodes, agents]

    u = states()
    done = torch.zeros(episodes, dtype=torch.bool, device=device)
    steps = torch.full((episodes,), max_steps, dtype=torch.long, device=device)
    positions, rm_states, flags, labels = [], [], [], []

    def keep(t: TensorDictBase, lab: list[str]) -> None:
        positions.append(t["agents", "observation"][0].tolist())
        rm_states.append(u[0].tolist())
        flags.append(t["flags"][0].tolist())
        labels.append(lab)

    if record:
        keep(td, [])
    for t in range(1, max_steps + 1):
        obs = td["agents", "observation"]
        actions = torch.stack([learners[i].greedy(obs[:, i], u[:, i]) for i in range(n)], 1)
        final = torch.stack([u[:, i] == views[i].uA for i in range(n)], 1)
        actions = torch.where(final, torch.full_like(actions, NONE), actions)
        td["agents", "action"] = actions
        nxt = env.step(td)["next"]
        label = nxt["label"]
        u = states()
        finished = nxt["terminated"].reshape(-1) & ~done
        steps = torch.where(finished, torch.full_like(steps, t), steps)
        done |= finished
        if record and (not bool(done[0]) or bool(finished[0])):
            keep(nxt, sorted(bits_to_label(int(label[0]), team)))
        if bool(done.all()):
            break
        td = nxt
    succ = done.tolist()
    if not record:
        return EvalResult(float(done.float().mean()), float(steps.float().mean()), succ,
                          steps.tolist())
    return EvalResult(float(done.float().mean()), float(steps.float().mean()), succ,
                      steps.tolist(), positions, rm_states, flags, labels,
                      tuple(base.flag_names))
