"""RM-state-conditioned Q-networks: one forward pass gives Q(s, u, a) for every RM state u.

Observations are the agent's own ``(row, col)`` (``obs_mode="position"`` of the envs). Both
networks embed row and column separately (``nn.Embedding(H, d)`` and ``nn.Embedding(W, d)``),
which equals a linear layer on the row and column one-hots without materialising them: the
input costs ``(H + W) d`` parameters, 100 d on a 50x50 map, not ``H W``.

* :class:`HeadsQNet`: a shared torso (embeddings + MLP) and one linear head per RM state,
  i.e. one ``hidden -> |U| x |A|`` layer.
* :class:`PerStateQNet`: one small, independent network per RM state, their parameters
  stacked along a leading ``|U|`` axis and evaluated together with batched matmuls (the
  single-agent ``reward_machines`` code keeps one net per RM state).

Both return ``[B, |U|, |A|]``. ``make_qnet`` builds either; :func:`transfer` copies what
survives an RM change into a freshly built net (``--warm-start``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import torch
from torch import nn

QNET_KINDS = ("heads", "per-state")


class HeadsQNet(nn.Module):
    """Shared torso over the observation, one linear head per RM state."""

    def __init__(self, height: int, width: int, n_states: int, n_actions: int,
                 hidden: int = 64, embed: int = 32) -> None:
        super().__init__()
        self.n_states, self.n_actions = n_states, n_actions
        self.row, self.col = nn.Embedding(height, embed), nn.Embedding(width, embed)
        self.torso = nn.Sequential(nn.ReLU(), nn.Linear(2 * embed, hidden), nn.ReLU())
        self.heads = nn.Linear(hidden, n_states * n_actions)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """``obs [B, 2]`` (row, col) long -> ``Q [B, |U|, |A|]``."""
        x = torch.cat([self.row(obs[..., 0]), self.col(obs[..., 1])], -1)
        return self.heads(self.torso(x)).unflatten(-1, (self.n_states, self.n_actions))


class PerStateQNet(nn.Module):
    """``|U|`` independent networks (embeddings, one hidden layer, output), stacked."""

    def __init__(self, height: int, width: int, n_states: int, n_actions: int,
                 hidden: int = 64, embed: int = 32) -> None:
        super().__init__()
        self.n_states, self.n_actions = n_states, n_actions
        u = n_states

        def uniform(*shape: int, fan_in: int) -> nn.Parameter:
            bound = 1.0 / math.sqrt(fan_in)
            return nn.Parameter(torch.empty(*shape).uniform_(-bound, bound))

        self.row = nn.Parameter(torch.randn(u, height, embed))
        self.col = nn.Parameter(torch.randn(u, width, embed))
        self.w1 = uniform(u, 2 * embed, hidden, fan_in=2 * embed)
        self.b1 = uniform(u, 1, hidden, fan_in=2 * embed)
        self.w2 = uniform(u, hidden, n_actions, fan_in=hidden)
        self.b2 = uniform(u, 1, n_actions, fan_in=hidden)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        x = torch.cat([self.row[:, obs[:, 0]], self.col[:, obs[:, 1]]], -1)  # [U, B, 2e]
        h = torch.relu(torch.baddbmm(self.b1, torch.relu(x), self.w1))
        return torch.baddbmm(self.b2, h, self.w2).transpose(0, 1)  # [B, U, A]


def make_qnet(kind: str, height: int, width: int, n_states: int, n_actions: int,
              hidden: int = 64, embed: int = 32) -> nn.Module:
    """A Q-network of ``kind`` (``"heads"`` or ``"per-state"``)."""
    if kind == "heads":
        return HeadsQNet(height, width, n_states, n_actions, hidden, embed)
    if kind == "per-state":
        return PerStateQNet(height, width, n_states, n_actions, hidden, embed)
    raise ValueError(f"unknown Q-network {kind!r}; choose one of {', '.join(QNET_KINDS)}")


@torch.no_grad()
def transfer(old: nn.Module, new: nn.Module, survivors: Mapping[int, int]) -> None:
    """Warm start: copy into ``new`` the shared torso of ``old`` and the parameters of RM
    states that survive, ``survivors[new_u] = old_u``. Other heads keep their fresh init."""
    if type(old) is not type(new):
        raise ValueError("transfer needs two networks of the same kind")
    if isinstance(new, HeadsQNet):
        for name in ("row", "col", "torso"):
            getattr(new, name).load_state_dict(getattr(old, name).state_dict())
        a = new.n_actions
        for nu, ou in survivors.items():
            new.heads.weight[nu * a:(nu + 1) * a] = old.heads.weight[ou * a:(ou + 1) * a]
            new.heads.bias[nu * a:(nu + 1) * a] = old.heads.bias[ou * a:(ou + 1) * a]
        return
    for name, p in new.named_parameters():
        q = getattr(old, name)
        for nu, ou in survivors.items():
            p[nu] = q[ou]
