"""One agent's two Q-learners behind one interface: deep (DQN over RM-state heads) and
tabular. Training steps the whole team's learners as one (:mod:`deeprm.training.team_learners`,
tested against these); these serve a single agent, e.g. on a user's env.

Both learn Q(s, u, a) for every RM state u of the current RM from the same relabelled
transitions (:mod:`deeprm.modules.qrm`); only storage and update differ:

* :class:`DeepQ`: a TorchRL replay buffer of ``(observation, action, next observation,
  label, terminated)``; each ``observe`` adds the batch and takes one gradient step of
  :class:`~deeprm.modules.qrm.QRMLoss`. The buffer keeps labels, so it survives RM changes.
* :class:`TabularQ`: the original's decentralised QRM: a table ``Q[cell, u, a]`` updated
  online for every u with step size alpha, Boltzmann exploration.

``reset(rm)`` is the paper's ``InitializeQ`` after relearning (``--warm-start`` keeps what
survives in the deep learner).
"""

from __future__ import annotations

import logging
from typing import Protocol

import torch
from tensordict import TensorDict
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.objectives import HardUpdate, SoftUpdate

from deeprm.config import LearnerConfig
from deeprm.envs.grid import N_ACTIONS
from deeprm.modules.qnet import make_qnet, transfer
from deeprm.modules.qrm import QRMLoss, qrm_targets
from deeprm.rm.tensor import TensorRM
from deeprm.training.nstep import nstep_transitions

logging.getLogger("torchrl").setLevel(logging.WARNING)


class QLearner(Protocol):
    """What Algorithm 1 needs of a Q-learner over (s, u, a), deep or tabular."""

    def greedy(self, obs: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        """argmax_a Q(obs, u, a) for a batch: ``[B]`` actions."""

    def act(self, obs: torch.Tensor, u: torch.Tensor, eps: float,
            gen: torch.Generator) -> torch.Tensor:
        """Exploring actions ``[B]``."""

    def observe(self, batch: TensorDict, step: int) -> float | None:
        """Learn from a batch of labelled transitions (QRM: for every u); the loss."""

    def reset(self, rm: TensorRM, survivors: dict[int, int] | None = None) -> None:
        """InitializeQ for the RM ``rm`` (after a relearn)."""

    def state_dict(self) -> dict: ...

    def load_state_dict(self, state: dict) -> None: ...


def epsilon(cfg: LearnerConfig, step: int | None) -> float:
    """Linear decay from ``eps_start`` to ``eps_end`` over ``eps_decay`` transitions;
    ``step=None`` (no goal trace seen yet by a learning agent): ``eps_start``."""
    if step is None:
        return cfg.eps_start
    frac = min(1.0, max(step, 0) / cfg.eps_decay)
    return cfg.eps_start + frac * (cfg.eps_end - cfg.eps_start)


class DeepQ:
    """DQN with one head per RM state; ``observe`` = store + one gradient step."""

    def __init__(self, cfg: LearnerConfig, height: int, width: int, rm: TensorRM,
                 device: torch.device) -> None:
        self.cfg, self.hw, self.device = cfg, (height, width), device
        self.replay = TensorDictReplayBuffer(
            storage=LazyTensorStorage(cfg.buffer_size, device=device),
            batch_size=cfg.batch_size)
        self.gradient_steps = 0
        # n_step > 1: the last n steps' transitions ("done": the episode ended), oldest first
        self.window: list[TensorDict] = []
        self.reset(rm)

    def reset(self, rm: TensorRM, survivors: dict[int, int] | None = None) -> None:
        """New network for ``rm``'s state count (fresh, or warm-started from the old one)."""
        cfg = self.cfg
        net = make_qnet(cfg.qnet, *self.hw, rm.n_states, N_ACTIONS, cfg.hidden, cfg.embed)
        net = net.to(self.device)
        if survivors is not None and hasattr(self, "loss"):
            transfer(self.loss.value_network, net, survivors)
        self.rm = rm
        self.loss = QRMLoss(net, rm, gamma=cfg.gamma, double=cfg.double,
                            advantage=cfg.advantage)
        self.optim = torch.optim.Adam(net.parameters(), lr=cfg.lr)
        self.updater = self._updater()

    def _updater(self) -> HardUpdate | SoftUpdate:
        """The target parameters' updater: Polyak averaging with ``tau`` > 0 (every gradient
        step), else a hard copy every ``target_update`` gradient steps, counted over the
        whole run, relearns included (so a checkpoint's gradient step count is the clock)."""
        if self.cfg.tau > 0:
            return SoftUpdate(self.loss, tau=self.cfg.tau)
        # stepped only when a copy is due (observe): interval 1 copies on each step() call
        return HardUpdate(self.loss, value_network_update_interval=1)

    @property
    def net(self) -> torch.nn.Module:
        return self.loss.value_network

    @torch.no_grad()
    def greedy(self, obs: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        q = self.net(obs)
        return q[torch.arange(len(u), device=u.device), u].argmax(-1)

    def act(self, obs: torch.Tensor, u: torch.Tensor, eps: float,
            gen: torch.Generator) -> torch.Tensor:
        """Epsilon-greedy on Q(s, u, .)."""
        greedy = self.greedy(obs, u)
        b = len(u)
        explore = torch.rand(b, generator=gen, device=gen.device) < eps
        rand = torch.randint(0, N_ACTIONS, (b,), generator=gen, device=gen.device)
        return torch.where(explore.to(greedy.device), rand.to(greedy.device), greedy)

    def observe(self, batch: TensorDict, step: int) -> float | None:
        """Store the transitions; one gradient step once ``learning_starts`` is reached.

        With ``n_step > 1`` a transition enters the replay n steps late, as an n-step
        transition (:func:`~deeprm.training.nstep.nstep_transitions`); ``batch["done"]``
        marks the end of an episode."""
        if self.cfg.n_step == 1:
            self.replay.extend(batch)
        else:
            self.window.append(batch)
            if len(self.window) == self.cfg.n_step:
                self.replay.extend(nstep_transitions(self.window))
                del self.window[0]
        if step < self.cfg.learning_starts or len(self.replay) == 0:
            return None
        sample = self.replay.sample()
        loss = self.loss(sample)["loss"]
        self.optim.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(self.net.parameters(), 10.0)
        self.optim.step()
        self.gradient_steps += 1
        if self.cfg.tau > 0 or self.gradient_steps % self.cfg.target_update == 0:
            self.updater.step()
        return float(loss.detach())

    def state_dict(self) -> dict:
        return {"net": self.loss.state_dict(), "optim": self.optim.state_dict(),
                "replay": self.replay.state_dict(), "gradient_steps": self.gradient_steps,
                "window": [td.clone() for td in self.window]}

    def load_state_dict(self, state: dict) -> None:
        self.gradient_steps = state["gradient_steps"]
        self.updater = self._updater()  # (its init copies online into target: load after)
        self.loss.load_state_dict(state["net"])
        self.optim.load_state_dict(state["optim"])
        self.replay.load_state_dict(state["replay"])
        self.window = list(state.get("window", []))


class TabularQ:
    """Exact Q-table over (cell, u, a): the original's tabular decentralised QRM."""

    def __init__(self, cfg: LearnerConfig, height: int, width: int, rm: TensorRM,
                 device: torch.device) -> None:
        self.cfg, self.hw, self.device = cfg, (height, width), device
        self.reset(rm)

    def reset(self, rm: TensorRM, survivors: dict[int, int] | None = None) -> None:
        del survivors  # the table restarts from zero, as the paper's InitializeQ
        self.rm = rm
        self.q = torch.zeros(self.hw[0] * self.hw[1], rm.n_states, N_ACTIONS,
                             device=self.device)

    def _cell(self, obs: torch.Tensor) -> torch.Tensor:
        return obs[..., 0] * self.hw[1] + obs[..., 1]

    @torch.no_grad()
    def greedy(self, obs: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        return self.q[self._cell(obs), u].argmax(-1)

    def act(self, obs: torch.Tensor, u: torch.Tensor, eps: float,
            gen: torch.Generator) -> torch.Tensor:
        """Boltzmann exploration with inverse temperature ``beta`` (the original's)."""
        del eps
        logits = self.cfg.beta * self.q[self._cell(obs), u]
        return torch.multinomial(torch.softmax(logits, -1), 1, generator=gen)[:, 0]

    def observe(self, batch: TensorDict, step: int) -> float | None:
        """Online QRM update of every RM state's Q-value for each transition."""
        del step
        s, s2 = self._cell(batch["observation"]), self._cell(batch["next", "observation"])
        target = qrm_targets(self.rm, self.q[s2], batch["label"], batch["terminated"],
                             self.cfg.gamma)  # [B, |U|]
        u = torch.arange(self.rm.n_states, device=self.device).expand_as(target)
        a = batch["action"][:, None].expand_as(target)
        cells = s[:, None].expand_as(target)
        valid = u != self.rm.uA
        cells, u, a, target = cells[valid], u[valid], a[valid], target[valid]
        old = self.q[cells, u, a]
        self.q[cells, u, a] = old + self.cfg.alpha * (target - old)
        return float((target - old).abs().mean()) if len(old) else None

    def state_dict(self) -> dict:
        return {"q": self.q.clone()}

    def load_state_dict(self, state: dict) -> None:
        self.q = state["q"].to(self.device)

