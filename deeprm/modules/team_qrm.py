"""QRM's loss for the whole team in one pass: :class:`~deeprm.modules.qrm.QRMLoss` with an
agent axis.

A replayed batch is ``[N, B]`` (B transitions of each agent, agent i's labels over its own
alphabet). For every agent i, transition and RM state u < capacity (paper, Alg. 1
l.14-17), through the team's padded :class:`~deeprm.rm.team_tensor.TeamRM`:

    u', r  = delta_u^i(u, label), delta_r^i(u, u')
    target = r + gamma * (1 - [u' = uA_i or terminated]) * max_a' Qbar_i(s', u', a')

With ``--shaping`` the reward is ``r + gamma Phi_i(u') - Phi_i(u)`` (potential-based
shaping from the RM, :mod:`deeprm.rm.potential`; ``TeamRM.potential``).

Agent i's loss is the mean over its B transitions and its valid states (u < |U_i|,
u != uA_i) of the smooth-L1 TD error, as its own ``QRMLoss`` would give; the module's
``loss`` is their sum, so one backward pass gives every agent its own gradient (no
parameter is shared). ``loss_per_agent`` keeps the N values.
"""

from __future__ import annotations

import copy

import torch
from tensordict import TensorDict, TensorDictBase, TensorDictParams
from torch import nn
from torchrl.objectives import LossModule

from deeprm.modules.team_qnet import TeamQNet
from deeprm.rm.team_tensor import TeamRM


def team_next_values(q_next: torch.Tensor, u_next: torch.Tensor,
                     q_next_online: torch.Tensor | None = None) -> torch.Tensor:
    """``max_a' Qbar(s', u'(u), a')`` ``[N, B, U]`` from ``q_next [N, B, U, A]``."""
    idx = u_next[..., None].expand(*u_next.shape, q_next.shape[-1])
    q_u = torch.gather(q_next, 2, idx)
    if q_next_online is None:
        return q_u.max(-1).values
    greedy = torch.gather(q_next_online, 2, idx).argmax(-1, keepdim=True)
    return torch.gather(q_u, -1, greedy).squeeze(-1)


def team_targets(rm: TeamRM, q_next: torch.Tensor, label: torch.Tensor,
                 terminated: torch.Tensor, gamma: float,
                 q_next_online: torch.Tensor | None = None) -> torch.Tensor:
    """One-step QRM targets ``[N, B, U]`` for labels and ``terminated`` ``[N, B]``."""
    u_next, reward = rm.step_all(label)
    stop = rm.final(u_next) | terminated[..., None].bool()
    v = team_next_values(q_next, u_next, q_next_online)
    go_on = gamma * (~stop).to(v.dtype)
    if rm.potential is not None:  # r + gamma Phi(u') - Phi(u), Phi = 0 once stopped
        u = torch.arange(rm.capacity, device=label.device).expand_as(u_next)
        reward = reward + go_on * rm.phi(u_next) - rm.phi(u)
    return reward + go_on * v


def team_targets_n(rm: TeamRM, q_next: torch.Tensor, labels: torch.Tensor,
                   steps: torch.Tensor, terminated: torch.Tensor, gamma: float,
                   q_next_online: torch.Tensor | None = None) -> torch.Tensor:
    """n-step QRM targets ``[N, B, U]`` (:func:`deeprm.modules.qrm.nstep_relabel` for
    every agent): ``labels [N, B, n]``, of which the first ``steps [N, B]`` count."""
    n_agents, b, n = labels.shape
    u = torch.arange(rm.capacity, device=labels.device).expand(n_agents, b, rm.capacity)
    ret = torch.zeros(u.shape, device=labels.device)
    done = rm.final(u)
    steps = steps[..., None]
    for j in range(n):
        active = (j < steps) & ~done
        u_next, reward = rm.step(u, labels[..., j : j + 1].expand_as(u))
        ret = ret + (gamma ** j) * reward * active
        u = torch.where(active, u_next, u)
        done = done | rm.final(u)
    bootstrap = torch.pow(torch.full_like(ret, gamma), steps) * (
        ~done & ~terminated[..., None].bool())
    if rm.potential is not None:  # the shaping telescopes: gamma^k Phi(u_k) - Phi(u_0)
        u0 = torch.arange(rm.capacity, device=labels.device).expand_as(u)
        ret = ret + bootstrap * rm.phi(u) - rm.phi(u0)
    return ret + bootstrap * team_next_values(q_next, u, q_next_online)


class TeamQRMLoss(LossModule):
    """The team's DQN loss over every RM state (module docstring). A TorchRL
    ``LossModule`` whose target parameters TorchRL's ``HardUpdate`` / ``SoftUpdate``
    refresh, as :class:`~deeprm.modules.qrm.QRMLoss`; it reads ``observation``,
    ``action``, ``label``, ``terminated``, ``steps`` (n-step) and
    ``("next", "observation")`` of an ``[N, B]`` TensorDict."""

    value_network: TeamQNet
    value_network_params: TensorDictParams
    target_value_network_params: TensorDictParams

    def __init__(self, value_network: TeamQNet, rm: TeamRM, *, gamma: float = 0.9,
                 double: bool = False, advantage: float = 0.0) -> None:
        super().__init__()
        self.convert_to_functional(value_network, "value_network", create_target_params=True)
        self._target_network = copy.deepcopy(value_network).requires_grad_(False)
        self._modules["target_value_network_params"].to_module(self._target_network)
        self.rm, self.gamma, self.double = rm, float(gamma), bool(double)
        self.advantage = float(advantage)

    def _forward_value_estimator_keys(self, **kwargs) -> None:
        pass  # QRM's own targets

    @torch.no_grad()
    def copy_to_target(self, i: int) -> None:
        """Agent ``i``'s target slice := its online slice (its InitializeQ)."""
        for p, t in zip(self.value_network.parameters(), self._target_network.parameters(),
                        strict=True):
            t[i] = p[i]

    @torch.no_grad()
    def targets(self, td: TensorDictBase) -> torch.Tensor:
        """The QRM targets ``[N, B, U]`` of a batch for every RM state (module docstring)."""
        nxt, label, term = td["next", "observation"], td["label"], td["terminated"]
        q_next = self._target_network(nxt)
        online = self.value_network(nxt) if self.double else None
        if label.dim() == 3:  # n-step transitions
            return team_targets_n(self.rm, q_next, label, td["steps"], term, self.gamma,
                                  online)
        return team_targets(self.rm, q_next, label, term, self.gamma, online)

    def forward(self, td: TensorDictBase) -> TensorDict:
        obs = td["observation"]
        target = self.targets(td)
        q = self.value_network(obs)  # [N, B, U, A]
        a = td["action"][..., None, None].expand(*q.shape[:3], 1)
        if self.advantage:
            with torch.no_grad():
                q_bar = self._target_network(obs)
            gap = q_bar.max(-1).values - torch.gather(q_bar, -1, a).squeeze(-1)
            target = target - self.advantage * gap
        q_sa = torch.gather(q, -1, a).squeeze(-1)  # [N, B, U]
        valid = self.rm.valid[:, None, :].to(q_sa.dtype)
        err = nn.functional.smooth_l1_loss(q_sa, target, reduction="none") * valid
        count = (valid.sum((1, 2)) * q_sa.shape[1]).clamp(min=1)
        per_agent = err.sum((1, 2)) / count
        td_error = ((q_sa - target).abs().detach() * valid).sum((1, 2)) / count
        return TensorDict({"loss": per_agent.sum(), "loss_per_agent": per_agent.detach(),
                           "td_error": td_error}, batch_size=[])
