"""The isolated training env of one agent (teammates simulated), batched, for TorchRL.

Keys: ``observation`` (``[B, 2]`` row/col, or ``[B, H+W]`` one-hots; see ``base_env``),
``action`` ``[B]`` (up, right,
down, left, none), ``label`` ``[B]`` (bitmask over ``env.propositions``, the agent's local
propositions), ``cf_label`` ``[B]`` (the label with the simulated teammates' events as
they would come whatever the hidden progress: ``deeprm.envs.teammates``), ``subtask_done``
``[B, 1]``, ``reward`` ``[B, 1]`` (1 when the agent's own
sub-task is done: the environment's reward; QRM uses the RM's reward instead), ``state``
``[B]`` (the compiled state index: the agent's cell and progress flags, see
``deeprm.envs.compiled``; ``env.decode(state)`` gives cells and flags, named by
``env.flag_names``), ``step_count``. An episode ends when the sub-task is done (terminated)
or after ``max_steps`` (truncated). ``labelling="physical"`` gives the seed paper's labels
(see ``deeprm.envs.dynamics``); the default ``"gated"`` the original code's.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded

from deeprm.envs.base_env import GridEnvBase
from deeprm.envs.isolated_team import IsolatedTables
from deeprm.envs.layout import GridMap


class IsolatedGridEnv(GridEnvBase):
    """Agent ``agent`` (0-indexed) alone on its copy of the map, teammates simulated."""

    def __init__(self, gridmap: GridMap, agent: int, batch_size: int = 1, **kwargs) -> None:
        super().__init__(gridmap, int(agent), batch_size, **kwargs)
        self.agent = int(agent)
        self.flag_names: tuple[str, ...] = self.reference.flag_names
        tables = IsolatedTables.of(self.reference, self._obs_of_cell)
        self.compiled, self.teammates = tables.compiled, tables.teammates
        c = self.compiled
        self._obs_of_state = tables.obs_of_state
        # the counterfactual label of every table row, so a step gathers it like the label
        self._cf_label = tables.cf_label
        b, dev = self.batch_size, self.device
        obs, act, rew = self._agent_specs(tuple(b))
        self.observation_spec = Composite(
            **obs,
            state=Bounded(0, c.n_states - 1, b, dtype=torch.long, device=dev),
            subtask_done=Categorical(2, (*b, 1), dtype=torch.bool, device=dev),
            cf_label=Unbounded((*b,), dtype=torch.long, device=dev),
            **self._common_state_specs(), shape=b, device=dev,
        )
        self.action_spec, self.reward_spec = act, rew
        self._set_done_spec()

    def decode(self, state: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """State index ``[B]`` -> agent cell ``[B, 1]`` and progress flags ``[B, F]``."""
        return self.compiled.decode(state)

    def _out(self, state: torch.Tensor, step_count: torch.Tensor, label: torch.Tensor,
             terminated: torch.Tensor, cf_label: torch.Tensor | None = None) -> dict:
        return {
            "observation": self._obs_of_state.index_select(0, state),
            "state": state, "step_count": step_count, "label": label,
            "cf_label": label if cf_label is None else cf_label,
            "subtask_done": terminated, **self._done_entries(terminated, step_count),
        }

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        b = self.batch_size[0]
        state = self.compiled.initial(b)
        step_count = torch.zeros(b, 1, dtype=torch.long, device=self.device)
        label = torch.zeros(b, dtype=torch.long, device=self.device)
        mask = self._reset_mask(tensordict)
        if mask is not None:
            state = torch.where(mask, state, tensordict["state"])
            step_count = torch.where(mask[:, None], step_count, tensordict["step_count"])
            label = torch.where(mask, label, tensordict["label"])
        done = torch.zeros(b, 1, dtype=torch.bool, device=self.device)
        if mask is not None:
            done = torch.where(mask[:, None], done, tensordict["subtask_done"])
        return self._td(self._out(state, step_count, label, done))

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        u, c = self._uniforms(2, self.batch_size[0]), self.compiled
        row = c.index(tensordict["state"], tensordict["action"], u[0], u[1])
        done = c.done.index_select(0, row)[:, None]
        out = self._out(c.next.index_select(0, row), tensordict["step_count"] + 1,
                        c.label.index_select(0, row), done,
                        self._cf_label.index_select(0, row))
        out["reward"] = done.to(torch.float32)
        return self._td(out)
