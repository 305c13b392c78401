"""The team env: all N agents of a map in one grid, batched, TorchRL multi-agent keys.

Keys: ``("agents", "observation")`` (``[B, N, 2]`` row/col, or ``[B, N, H+W]`` one-hots;
see ``base_env``), ``("agents", "action")`` ``[B, N]``, ``("agents", "reward")``
``[B, N, 1]`` (the team reward: 1 on completing the task, shared), root ``done``/
``terminated``/``truncated`` ``[B, 1]``, ``label`` ``[B]`` (bitmask over
``env.propositions``, the team propositions), and the state: ``cells`` ``[B, N]`` (flat
cell of each agent), ``flags`` ``[B, F]`` (progress flags and, with
``labelling="physical"``, occupancy flags; named by ``env.flag_names``) and ``step_count``.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite

from deeprm.envs.base_env import GridEnvBase
from deeprm.envs.compiled import FastTeam
from deeprm.envs.layout import GridMap


class TeamGridEnv(GridEnvBase):
    """All agents of ``gridmap`` acting together. ``fast=False`` steps the reference code."""

    def __init__(self, gridmap: GridMap, batch_size: int = 1, *, fast: bool = True,
                 **kwargs) -> None:
        kwargs.pop("sync_prob", None)  # no simulated teammates in the team env
        super().__init__(gridmap, None, batch_size, **kwargs)
        self.dynamics = FastTeam(self.reference) if fast else self.reference
        self.n_agents = n = self.reference.n_movers
        self.flag_names = self.reference.flag_names
        b, dev, hw = self.batch_size, self.device, self.grid.height * self.grid.width
        obs, act, rew = self._agent_specs((*b, n))
        self.observation_spec = Composite(
            agents=obs,
            cells=Bounded(0, hw - 1, (*b, n), dtype=torch.long, device=dev),
            flags=Categorical(2, (*b, len(self.flag_names)), dtype=torch.bool, device=dev),
            **self._common_state_specs(), shape=b, device=dev,
        )
        self.action_spec = Composite(
            agents=Composite(action=act, shape=(*b, n), device=dev), shape=b, device=dev
        )
        self.reward_spec = Composite(
            agents=Composite(reward=rew, shape=(*b, n), device=dev), shape=b, device=dev
        )
        self._set_done_spec()
        self._no_coin = torch.ones(b[0], device=dev)

    def _out(self, cells: torch.Tensor, flags: torch.Tensor, step_count: torch.Tensor,
             label: torch.Tensor, terminated: torch.Tensor) -> dict:
        flat = cells.reshape(-1)
        agents = TensorDict._new_unsafe(
            {"observation": self._obs_of_cell.index_select(0, flat).view(*cells.shape, -1)},
            batch_size=cells.shape, device=self.device,
        )
        return {"agents": agents, "cells": cells, "flags": flags, "step_count": step_count,
                "label": label, **self._done_entries(terminated, step_count)}

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        b = self.batch_size[0]
        cells, flags = self.dynamics.initial(b)
        step_count = torch.zeros(b, 1, dtype=torch.long, device=self.device)
        label = torch.zeros(b, dtype=torch.long, device=self.device)
        terminated = torch.zeros(b, 1, dtype=torch.bool, device=self.device)
        mask = self._reset_mask(tensordict)
        if mask is not None:
            keep = ~mask
            cells = torch.where(keep[:, None], tensordict["cells"], cells)
            flags = torch.where(keep[:, None], tensordict["flags"], flags)
            step_count = torch.where(keep[:, None], tensordict["step_count"], step_count)
            label = torch.where(keep, tensordict["label"], label)
            terminated = keep[:, None] & tensordict["terminated"]
        return self._td(self._out(cells, flags, step_count, label, terminated))

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        cells = tensordict["cells"]
        u_slip = self._uniforms(cells.shape[0], self.n_agents)
        out = self.dynamics.step(cells, tensordict["flags"], tensordict["agents", "action"],
                                 u_slip, self._no_coin)  # no simulated teammates here
        res = self._out(out.cells, out.flags, tensordict["step_count"] + 1, out.label,
                        out.done[:, None])
        reward = res["terminated"].to(torch.float32)[:, None].expand(-1, self.n_agents, 1)
        res["agents"].set("reward", reward)
        return self._td(res)
