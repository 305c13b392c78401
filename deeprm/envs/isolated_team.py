"""All N agents' isolated training envs, ``n_envs`` each, stepped as one ``[N, B]`` batch.

Each agent's :class:`~deeprm.envs.isolated_env.IsolatedGridEnv` is a set of lookup tables
over its compiled state index s (``deeprm.envs.compiled``): the table row of a step is
``((s * 5 + a) * 3 + k) * 2 + c`` (k the slip class, c the simulated teammates' coin).
Here the agents' tables are concatenated, agent i's states shifted by the number of states
of the agents before it, so one ``index_select`` steps every env of every agent. The
dynamics, labels (``label``, ``cf_label``), the sub-task's end and the ``max_steps``
truncation are those of N separate ``IsolatedGridEnv``; only the random stream differs
(one generator for the team).

This is the training loop's hot path, so it is a plain object of tensors, not a TorchRL
``EnvBase``: a TorchRL step costs tens of microseconds of dispatch, which is the whole of
one of these steps. ``IsolatedGridEnv`` stays the TorchRL env of one agent.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from deeprm.envs.compiled import CompiledIsolated, slip_bounds, slip_class
from deeprm.envs.dynamics import Dynamics, make_dynamics
from deeprm.envs.grid import N_ACTIONS
from deeprm.envs.layout import GridMap
from deeprm.envs.teammates import TeammateEvents


@dataclass
class IsolatedTables:
    """One agent's isolated env as lookup tables over its compiled state s: the step
    tables of :class:`~deeprm.envs.compiled.CompiledIsolated`, the counterfactual label of
    every row (``deeprm.envs.teammates``) and the ``(row, col)`` of every state."""

    compiled: CompiledIsolated
    teammates: TeammateEvents
    cf_label: torch.Tensor
    obs_of_state: torch.Tensor

    @classmethod
    def of(cls, dyn: Dynamics, obs_of_cell: torch.Tensor) -> IsolatedTables:
        c, mates = CompiledIsolated(dyn), TeammateEvents(dyn)
        cf = mates.counterfactual(c.label, c.cell(c.row_state), c.cell(c.next), c.row_coin)
        cells = c.cell(torch.arange(c.n_states, device=obs_of_cell.device))
        return cls(c, mates, cf, obs_of_cell[cells])


@dataclass
class TeamStep:
    """One step of every env, each ``[N, B]``."""

    observation: torch.Tensor  # [N, B, 2] after the step
    label: torch.Tensor  # the agent's own label (bitmask over its propositions)
    cf_label: torch.Tensor  # the label with the simulated teammates' coin (teammates.py)
    terminated: torch.Tensor  # the agent's sub-task is done
    truncated: torch.Tensor  # max_steps reached


class IsolatedTeam:
    """N isolated envs of ``gridmap`` (one per agent), ``n_envs`` copies each."""

    def __init__(self, gridmap: GridMap, n_envs: int, *, device: torch.device | str = "cpu",
                 max_steps: int = 1000, slip: float = 0.02, sync_prob: float = 0.3,
                 labelling: str = "gated", seed: int = 0) -> None:
        self.device = torch.device(device)
        dyns = [make_dynamics(gridmap, i, slip=slip, sync_prob=sync_prob, labelling=labelling,
                              device=self.device) for i in range(gridmap.n_agents)]
        g = self.grid = dyns[0].grid
        obs_of_cell = g.positions(torch.arange(g.height * g.width, device=self.device))
        envs = [IsolatedTables.of(d, obs_of_cell) for d in dyns]
        self.max_steps = int(max_steps)
        self.n_agents, self.n_envs = len(envs), int(n_envs)
        self.propositions: tuple[tuple[str, ...], ...] = tuple(d.propositions for d in dyns)
        offsets, total = [], 0
        for e in envs:
            offsets.append(total)
            total += e.compiled.n_states
        pairs = list(zip(envs, offsets, strict=True))
        self._next = torch.cat([e.compiled.next + o for e, o in pairs])
        self._label = torch.cat([e.compiled.label for e in envs])
        self._cf_label = torch.cat([e.cf_label for e in envs])
        self._done = torch.cat([e.compiled.done for e in envs])
        self._obs = torch.cat([e.obs_of_state for e in envs])
        self._initial = torch.stack([e.compiled.initial(self.n_envs) + o
                                     for e, o in pairs])  # [N, B]
        self._bounds = slip_bounds(slip, self.device)
        self.sync_prob = float(sync_prob)
        self.rng = torch.Generator(device=self.device).manual_seed(int(seed))
        self.state = self._initial.clone()
        self.step_count = torch.zeros_like(self.state)

    @property
    def observation(self) -> torch.Tensor:
        """Each env's ``(row, col)``, ``[N, B, 2]``."""
        return self._obs[self.state]

    def reset(self, mask: torch.Tensor | None = None) -> None:
        """Reset every env, or those where ``mask [N, B]`` is set."""
        if mask is None:
            self.state = self._initial.clone()
            self.step_count = torch.zeros_like(self.state)
            return
        self.state = torch.where(mask, self._initial, self.state)
        self.step_count = torch.where(mask, 0, self.step_count)

    def step(self, action: torch.Tensor) -> TeamStep:
        """Step every env with ``action [N, B]``."""
        u = torch.rand((2, *self.state.shape), generator=self.rng, device=self.device)
        kc = torch.add(u[1] < self.sync_prob, slip_class(u[0], self._bounds), alpha=2)
        row = (kc + action * 6 + self.state * (6 * N_ACTIONS)).reshape(-1)
        shape = self.state.shape
        self.state = self._next.index_select(0, row).reshape(shape)
        self.step_count = self.step_count + 1
        return TeamStep(observation=self._obs[self.state],
                        label=self._label.index_select(0, row).reshape(shape),
                        cf_label=self._cf_label.index_select(0, row).reshape(shape),
                        terminated=self._done.index_select(0, row).reshape(shape),
                        truncated=self.step_count >= self.max_steps)

    def state_dict(self) -> dict:
        return {"state": self.state.clone(), "step_count": self.step_count.clone(),
                "rng": self.rng.get_state()}

    def load_state_dict(self, state: dict) -> None:
        self.state, self.step_count = state["state"], state["step_count"]
        self.rng.set_state(state["rng"])
