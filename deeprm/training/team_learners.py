"""The team's Q-learners: all N agents' deep or tabular QRM stepped as one.

The agents are independent learners (no parameter, gradient or sample crosses agents),
but their work per iteration is done in a constant number of tensor ops instead of N
rounds of small ones:

* :class:`TeamDeepQ`: one :class:`~deeprm.modules.team_qnet.TeamQNet` (every agent's
  RM-state-conditioned network, agent axis first), one :class:`TeamReplay`, one
  :class:`~deeprm.modules.team_qrm.TeamQRMLoss` and one :class:`BatchedAdam` step (per-agent
  bias correction and gradient clipping) per gradient step; ``gradient_steps`` of them per
  iteration (the update-to-data ratio is ``gradient_steps / n_envs``).
* :class:`TeamTabularQ`: every agent's table ``Q[cell, u, a]`` in one tensor
  ``[N, cells, U, A]``; the online QRM update of every RM state is one scatter.

``reset(i, rm)`` is the paper's InitializeQ for agent i alone after its relearn: its
slice is re-initialised (its optimizer state and target too), the others are untouched.
The RM-state axis is the team's capacity (the largest RM any agent has had), grown when
an agent's new RM is larger. Both learners read ``[N, B]`` TensorDicts (agent first).
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

import torch
from tensordict import TensorDict
from torchrl.objectives import HardUpdate, SoftUpdate

from deeprm.config import LearnerConfig
from deeprm.envs.grid import N_ACTIONS
from deeprm.modules.batched_adam import BatchedAdam, clip_grad_norm_per_agent
from deeprm.modules.qnet import make_qnet
from deeprm.modules.team_qnet import TeamQNet, copy_leading
from deeprm.modules.team_qrm import TeamQRMLoss, team_targets
from deeprm.rm.team_tensor import TeamRM
from deeprm.rm.tensor import TensorRM
from deeprm.training.nstep import nstep_transitions
from deeprm.training.team_replay import TeamReplay


def _explore(greedy: torch.Tensor, eps: torch.Tensor, gen: torch.Generator) -> torch.Tensor:
    """Epsilon-greedy: a uniform action with probability ``eps [N]``, per env."""
    explore = torch.rand(greedy.shape, generator=gen, device=gen.device) < eps[:, None]
    rand = torch.randint(0, N_ACTIONS, greedy.shape, generator=gen, device=gen.device)
    return torch.where(explore, rand, greedy)


class TeamDeepQ:
    """DQN with RM-state-conditioned networks for N agents at once (module docstring)."""

    def __init__(self, cfg: LearnerConfig, height: int, width: int, rms: Sequence[TensorRM],
                 device: torch.device, seed: int = 0, compiled: bool = False) -> None:
        self.cfg, self.hw, self.device = cfg, (height, width), device
        self.n_agents = len(rms)
        self.compiled = compiled
        self.rm = TeamRM(rms, device=device, shaping_gamma=cfg.gamma if cfg.shaping else None,
                         shaping_potential=cfg.shaping_potential)
        self.replay = TeamReplay(cfg.buffer_size, self.n_agents, device)
        self.gen = torch.Generator(device=device).manual_seed(int(seed))
        self.updates = 0  # gradient steps so far (the target updates' clock)
        self.window: list[TensorDict] = []  # n_step > 1: the last n steps' transitions
        self.net = TeamQNet(cfg.qnet, self.n_agents, height, width, self.rm.capacity,
                            N_ACTIONS, cfg.hidden, cfg.embed).to(device)
        for i, trm in enumerate(rms):
            self.net.load_agent(i, self._fresh(trm.n_states))
        self._build(BatchedAdam(self.net.parameters(), self.n_agents, cfg.lr))

    def _fresh(self, n_states: int) -> torch.nn.Module:
        c = self.cfg
        return make_qnet(c.qnet, *self.hw, n_states, N_ACTIONS, c.hidden, c.embed).to(self.device)

    def _build(self, optim: BatchedAdam, target: list[torch.Tensor] | None = None) -> None:
        """Loss, optimizer and target updater for ``self.net`` (``target``: the target
        parameters to keep; the updater's construction copies the online ones)."""
        cfg = self.cfg
        self.loss = TeamQRMLoss(self.net, self.rm, gamma=cfg.gamma, double=cfg.double,
                                advantage=cfg.advantage)
        self.optim = optim
        # torch.compile of forward and backward (AOT autograd); the RM's tables are
        # tensors read through the loss, so a relearn does not recompile
        self._loss_fn = torch.compile(self.loss) if self.compiled else self.loss
        self.updater = (SoftUpdate(self.loss, tau=cfg.tau) if cfg.tau > 0
                        else HardUpdate(self.loss, value_network_update_interval=1))
        if target is not None:
            with torch.no_grad():
                for t, old in zip(self.loss._target_network.parameters(), target, strict=True):
                    copy_leading(t, old)

    def reset(self, i: int, rm: TensorRM, survivors: dict[int, int] | None = None) -> None:
        """InitializeQ for agent ``i`` alone, for its new RM ``rm``."""
        self.rm = self.rm.with_agent(i, rm)
        if self.rm.capacity > self.net.capacity:  # grow every agent's state axis
            target = [t.detach().clone() for t in self.loss._target_network.parameters()]
            self.net = self.net.grown(self.rm.capacity)
            self._build(self.optim.grown(self.net.parameters()), target)
        self.loss.rm = self.rm
        self.net.load_agent(i, self._fresh(rm.n_states),
                            survivors if self.cfg.warm_start else None)
        self.loss.copy_to_target(i)
        self.optim.reset_agent(i)

    @torch.no_grad()
    def greedy(self, obs: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        """argmax_a Q_i(obs, u, a) ``[N, B]`` for ``obs [N, B, 2]``, ``u [N, B]``."""
        q = self.net(obs)
        return torch.gather(q, 2, u[..., None, None].expand(*u.shape, 1, q.shape[-1])
                            ).squeeze(2).argmax(-1)

    def act(self, obs: torch.Tensor, u: torch.Tensor, eps: torch.Tensor) -> torch.Tensor:
        """Epsilon-greedy actions ``[N, B]`` (agent i explores with ``eps[i]``)."""
        return _explore(self.greedy(obs, u), eps, self.gen)

    def observe(self, batch: TensorDict, step: int) -> float | None:
        """Store ``batch [N, B]``; once ``learning_starts`` is reached take
        ``gradient_steps`` gradient steps; the mean of the agents' losses."""
        cfg = self.cfg
        if cfg.n_step == 1:
            self.replay.extend(batch)
        else:
            self.window.append(batch)
            if len(self.window) == cfg.n_step:
                self.replay.extend(nstep_transitions(self.window))
                del self.window[0]
        if step < cfg.learning_starts or len(self.replay) == 0:
            return None
        total = 0.0
        for _ in range(cfg.gradient_steps):
            out = self._loss(self.replay.sample(cfg.batch_size, self.gen))
            self.optim.zero_grad()
            out["loss"].backward()
            clip_grad_norm_per_agent(self.optim.params, 10.0, self.n_agents)
            self.optim.step()
            self.updates += 1
            if cfg.tau > 0 or self.updates % cfg.target_update == 0:
                self.updater.step()
            total += float(out["loss_per_agent"].mean())
        return total / cfg.gradient_steps

    def _loss(self, batch: TensorDict) -> TensorDict:
        if self._loss_fn is self.loss:
            return self.loss(batch)
        try:
            return self._loss_fn(batch)
        except Exception as err:  # noqa: BLE001 - any compiler failure: eager instead
            print(f"torch.compile failed ({type(err).__name__}: {str(err)[:200]}); "
                  "training on eagerly", file=sys.stderr)
            self.compiled, self._loss_fn = False, self.loss
            return self.loss(batch)

    def state_dict(self) -> dict:
        return {"capacity": self.net.capacity, "loss": self.loss.state_dict(),
                "optim": self.optim.state_dict(), "replay": self.replay.state_dict(),
                "updates": self.updates, "gen": self.gen.get_state(),
                "window": [(td.to_dict(), list(td.batch_size)) for td in self.window]}

    def load_state_dict(self, state: dict) -> None:
        """Restore :meth:`state_dict` (after every agent's RM was restored with
        :meth:`reset`)."""
        if state["capacity"] > self.net.capacity:
            self.net = self.net.grown(state["capacity"])
            self._build(self.optim.grown(self.net.parameters()))
            self.rm = TeamRM(self.rm.rms, state["capacity"], self.device,
                             self.rm.shaping_gamma, self.rm.shaping_potential)
            self.loss.rm = self.rm
        self.loss.load_state_dict(state["loss"])
        self.optim.load_state_dict(state["optim"])
        self.replay.load_state_dict(state["replay"])
        self.updates = state["updates"]
        self.gen.set_state(state["gen"])
        self.window = [TensorDict(w, batch_size=shape) for w, shape in state["window"]]


class TeamTabularQ:
    """Every agent's exact Q-table ``[N, cells, U, A]``: the original's tabular
    decentralised QRM for the whole team in one update per step."""

    def __init__(self, cfg: LearnerConfig, height: int, width: int, rms: Sequence[TensorRM],
                 device: torch.device, seed: int = 0) -> None:
        self.cfg, self.hw, self.device = cfg, (height, width), device
        self.n_agents = len(rms)
        self.rm = TeamRM(rms, device=device, shaping_gamma=cfg.gamma if cfg.shaping else None,
                         shaping_potential=cfg.shaping_potential)
        self.gen = torch.Generator(device=device).manual_seed(int(seed))
        self.q = torch.zeros(self.n_agents, height * width, self.rm.capacity, N_ACTIONS,
                             device=device)

    def reset(self, i: int, rm: TensorRM, survivors: dict[int, int] | None = None) -> None:
        del survivors  # the table restarts from zero, as the paper's InitializeQ
        self.rm = self.rm.with_agent(i, rm)
        if self.rm.capacity > self.q.shape[2]:
            grown = self.q.new_zeros(*self.q.shape[:2], self.rm.capacity, N_ACTIONS)
            copy_leading(grown, self.q)
            self.q = grown
        self.q[i] = 0

    def _values(self, obs: torch.Tensor) -> torch.Tensor:
        """``Q_i(obs)`` ``[N, B, U, A]``."""
        cell = obs[..., 0] * self.hw[1] + obs[..., 1]
        return self.q[torch.arange(self.n_agents, device=obs.device)[:, None], cell]

    def _at(self, obs: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        """``Q_i(obs, u, .)`` ``[N, B, A]``."""
        cell = obs[..., 0] * self.hw[1] + obs[..., 1]
        return self.q[torch.arange(self.n_agents, device=obs.device)[:, None], cell, u]

    @torch.no_grad()
    def greedy(self, obs: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        return self._at(obs, u).argmax(-1)

    def act(self, obs: torch.Tensor, u: torch.Tensor, eps: torch.Tensor | None) -> torch.Tensor:
        """Boltzmann exploration with inverse temperature ``beta`` (the original's)."""
        del eps
        probs = torch.softmax(self.cfg.beta * self._at(obs, u), -1).reshape(-1, N_ACTIONS)
        return torch.multinomial(probs, 1, generator=self.gen).reshape(u.shape)

    def observe(self, batch: TensorDict, step: int) -> float | None:
        """Online QRM update of every RM state's Q-value for each transition."""
        del step
        obs, nxt = batch["observation"], batch["next", "observation"]
        target = team_targets(self.rm, self._values(nxt), batch["label"],
                              batch["terminated"], self.cfg.gamma)  # [N, B, U]
        n, b, cap = target.shape
        cells = self.q.shape[1]
        cell = obs[..., 0] * self.hw[1] + obs[..., 1]
        agent = torch.arange(n, device=self.device)[:, None, None]
        u = torch.arange(cap, device=self.device)
        idx = (((agent * cells + cell[..., None]) * cap + u) * N_ACTIONS
               + batch["action"][..., None])  # [N, B, U]
        valid = self.rm.valid[:, None, :].expand(n, b, cap)
        idx, target = idx[valid], target[valid]
        flat = self.q.view(-1)
        old = flat[idx]
        flat[idx] = old + self.cfg.alpha * (target - old)
        return float((target - old).abs().mean()) if len(old) else None

    def state_dict(self) -> dict:
        return {"q": self.q.clone(), "gen": self.gen.get_state()}

    def load_state_dict(self, state: dict) -> None:
        self.q = state["q"].to(self.device)
        self.gen.set_state(state["gen"])
        if self.q.shape[2] > self.rm.capacity:
            self.rm = TeamRM(self.rm.rms, self.q.shape[2], self.device,
                             self.rm.shaping_gamma, self.rm.shaping_potential)


TeamLearner = TeamDeepQ | TeamTabularQ


COMPILE_FROM = 200_000  # agent-iterations from which --compile auto compiles


def make_team_learner(agent: str, cfg: LearnerConfig, height: int, width: int,
                      rms: Sequence[TensorRM], device: torch.device, seed: int = 0,
                      iterations: int = 0) -> TeamLearner:
    """The team learner of kind ``agent`` (``"deep"`` or ``"tabular"``) for a run of
    ``iterations`` iterations (which decides ``--compile auto``)."""
    if agent != "deep":
        return TeamTabularQ(cfg, height, width, rms, device, seed)
    compiled = cfg.compile == "on" or (
        cfg.compile == "auto" and iterations * len(rms) >= COMPILE_FROM)
    return TeamDeepQ(cfg, height, width, rms, device, seed, compiled)
