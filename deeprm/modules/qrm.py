"""QRM as counterfactual relabelling of replayed transitions over every RM state.

The replay buffer stores ``(observation, action, next_observation, label, terminated)``:
labels, not RM states, so its contents stay valid when the RM is relearnt. For a sampled
transition and **every** RM state u (paper, Alg. 1 l.14-17):

    u', r  = delta_u(u, label), delta_r(u, u')
    target = r + gamma * (1 - [u' = uA or terminated]) * max_a' Qbar(s', u', a')

``terminated`` is the env's own "sub-task done" (the episode cannot go on). uA has no
Q-function (no outgoing edges), so its rows are masked out of the loss. The ``--rm none``
baseline is the ordinary RM ``u0 -done-> uA``: its labels carry the env's ``done`` bit
(:meth:`~deeprm.envs.rm_transform.RewardMachineTransform.with_done`).

:class:`QRMLoss` is a TorchRL ``LossModule`` whose target parameters a TorchRL updater
refreshes (hard copies every ``target_update`` steps, or Polyak averaging with ``--tau``);
with ``double=True`` the greedy next action is picked by the online network (Double DQN).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import torch
from tensordict import TensorDict, TensorDictBase, TensorDictParams
from tensordict.utils import NestedKey
from torch import nn
from torchrl.objectives import LossModule

from deeprm.rm.tensor import TensorRM


def relabel(rm: TensorRM, label: torch.Tensor, terminated: torch.Tensor
            ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """``(u_next, reward, stop)``, each ``[B, |U|]``: the RM step from every state u, its
    reward and whether bootstrapping stops (u' = uA or the env terminated)."""
    u_next, reward = rm.step_all(label)
    term = terminated.reshape(-1, 1).bool()
    return u_next, reward, (u_next == rm.uA) | term


def qrm_targets(rm: TensorRM, q_next: torch.Tensor, label: torch.Tensor,
                terminated: torch.Tensor, gamma: float,
                q_next_online: torch.Tensor | None = None) -> torch.Tensor:
    """Targets ``[B, |U|]`` from next-state values ``q_next [B, |U|, |A|]`` (target net).

    ``q_next_online`` (Double DQN) picks the greedy action that ``q_next`` evaluates."""
    u_next, reward, stop = relabel(rm, label, terminated)
    v = next_values(q_next, u_next, q_next_online)
    return reward + gamma * (~stop).to(v.dtype) * v


def next_values(q_next: torch.Tensor, u_next: torch.Tensor,
                q_next_online: torch.Tensor | None = None) -> torch.Tensor:
    """``max_a' Qbar(s', u'(u), a')`` for every u, ``[B, |U|]``; with ``q_next_online``
    (Double DQN) the online net picks a' and the target net values it."""
    idx = u_next[..., None].expand(-1, -1, q_next.shape[-1])
    q_u = torch.gather(q_next, 1, idx)  # [B, |U|, |A|]: Qbar(s', u'(u), .)
    if q_next_online is None:
        return q_u.max(-1).values
    greedy = torch.gather(q_next_online, 1, idx).argmax(-1, keepdim=True)
    return torch.gather(q_u, -1, greedy).squeeze(-1)


def nstep_relabel(rm: TensorRM, labels: torch.Tensor, steps: torch.Tensor,
                  terminated: torch.Tensor, gamma: float
                  ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """n-step QRM from every RM state: ``(u_k, ret, bootstrap)``, each ``[B, |U|]``.

    ``labels [B, n]`` are the labels of steps t..t+n-1, of which the first ``steps [B]``
    (k, 1 <= k <= n) belong to the episode; ``terminated [B]`` is the env's own end at step
    t+k-1. From each u the RM is stepped along the k labels: ``ret`` is the discounted
    reward (gamma^j on entering uA at step j, after which the RM stops), ``u_k`` the state
    after them, ``bootstrap`` the factor gamma^k of ``max Qbar(s_{t+k}, u_k)`` (0 once uA
    is reached or the env terminated). With n = 1 this is :func:`relabel`'s target."""
    b, n = labels.shape
    n_u = rm.n_states
    u = torch.arange(n_u, device=labels.device).expand(b, n_u)
    ret = torch.zeros(b, n_u, device=labels.device)
    done = u == rm.uA
    steps = steps.reshape(b, 1)
    term = terminated.reshape(b, 1).bool()
    for j in range(n):
        active = (j < steps) & ~done
        u_next, reward = rm.step(u, labels[:, j : j + 1].expand(b, n_u))
        ret = ret + (gamma ** j) * reward * active
        u = torch.where(active, u_next, u)
        done = done | (u == rm.uA)
    bootstrap = torch.pow(torch.full_like(ret, gamma), steps) * (~done & ~term)
    return u, ret, bootstrap


def qrm_targets_n(rm: TensorRM, q_next: torch.Tensor, labels: torch.Tensor,
                  steps: torch.Tensor, terminated: torch.Tensor, gamma: float,
                  q_next_online: torch.Tensor | None = None) -> torch.Tensor:
    """n-step targets ``[B, |U|]`` (:func:`nstep_relabel`) from ``q_next``, the target
    net's values at s_{t+k}."""
    u_k, ret, bootstrap = nstep_relabel(rm, labels, steps, terminated, gamma)
    return ret + bootstrap * next_values(q_next, u_k, q_next_online)


class QRMLoss(LossModule):
    """DQN loss over every RM state of each replayed transition (see the module docstring).

    A TorchRL ``LossModule``: the Q-network's parameters are held functionally
    (``convert_to_functional``) with a target copy, ``target_value_network_params``, which a
    TorchRL updater (``HardUpdate`` / ``SoftUpdate``) refreshes; the keys it reads are
    configurable with ``set_keys`` (defaults: ``observation``, ``action``, ``label``,
    ``terminated``, ``steps``, ``("next", "observation")``). n-step transitions have a
    ``[B, n]`` label and ``steps`` says how many of the n count. Writes ``loss`` and
    ``td_error``.
    """

    @dataclass
    class _AcceptedKeys:
        observation: NestedKey = "observation"
        action: NestedKey = "action"
        label: NestedKey = "label"
        terminated: NestedKey = "terminated"
        steps: NestedKey = "steps"
        next_observation: NestedKey = ("next", "observation")

    default_keys = _AcceptedKeys
    tensor_keys: _AcceptedKeys
    value_network: nn.Module
    value_network_params: TensorDictParams
    target_value_network_params: TensorDictParams

    def __init__(self, value_network: nn.Module, rm: TensorRM, *, gamma: float = 0.9,
                 double: bool = False, loss: str = "smooth_l1", advantage: float = 0.0) -> None:
        super().__init__()
        if loss not in ("smooth_l1", "l2"):
            raise ValueError(f"loss must be smooth_l1 or l2, got {loss!r}")
        self.convert_to_functional(value_network, "value_network", create_target_params=True)
        # a copy of the network that holds the target parameters themselves (the updaters
        # write them in place), so a target forward needs no swap of parameters
        self._target_network = copy.deepcopy(value_network).requires_grad_(False)
        # (read from _modules: the attribute warns until an updater is associated)
        self._modules["target_value_network_params"].to_module(self._target_network)
        self.rm, self.gamma, self.double = rm, float(gamma), bool(double)
        self.loss_kind = loss
        self.advantage = float(advantage)
        self._valid = torch.arange(rm.n_states) != rm.uA

    def _forward_value_estimator_keys(self, **kwargs) -> None:
        pass  # no value estimator: the targets are QRM's own (qrm_targets, qrm_targets_n)

    def target_values(self, obs: torch.Tensor) -> torch.Tensor:
        """Qbar(obs, u, .) ``[B, |U|, |A|]`` from the target parameters."""
        with torch.no_grad():
            return self._target_network(obs)

    def forward(self, td: TensorDictBase) -> TensorDict:
        keys = self.tensor_keys
        obs, nxt, label = td[keys.observation], td[keys.next_observation], td[keys.label]
        with torch.no_grad():
            q_next = self.target_values(nxt)
            online = self.value_network(nxt) if self.double else None
            if label.ndim == 2:  # n-step transitions (DeepQ with n_step > 1)
                target = qrm_targets_n(self.rm, q_next, label, td[keys.steps],
                                       td[keys.terminated], self.gamma, online)
            else:
                target = qrm_targets(self.rm, q_next, label, td[keys.terminated],
                                     self.gamma, online)
        q = self.value_network(obs)  # [B, |U|, |A|]
        a = td[keys.action].reshape(-1, 1, 1).expand(-1, q.shape[1], 1)
        if self.advantage:  # advantage learning: widen the action gap at s, for every u
            q_bar = self.target_values(obs)
            gap = q_bar.max(-1).values - torch.gather(q_bar, -1, a).squeeze(-1)
            target = target - self.advantage * gap
        q_sa = torch.gather(q, -1, a).squeeze(-1)[:, self._valid]
        target = target[:, self._valid]
        if self.loss_kind == "l2":
            value = (q_sa - target).pow(2).mean()
        else:
            value = nn.functional.smooth_l1_loss(q_sa, target)
        return TensorDict({"loss": value, "td_error": (q_sa - target).abs().mean().detach()},
                          batch_size=[])
