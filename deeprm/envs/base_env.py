"""Shared machinery of the two TorchRL grid environments (see ``team_env``/``isolated_env``).

Both carry the simulation state in the tensordict, so ``_step`` is a pure function of its
input plus the env's own ``torch.Generator`` (slip and the teammates' coin); ``set_seed``
makes runs repeatable.

``observation`` is the agent's own position, in one of two forms (``obs_mode``):

* ``"position"`` (default): ``(row, col)`` as int64 ``[..., 2]``. The Q-networks of
  ``deeprm.modules`` embed row and column separately, which equals a linear layer on the
  concatenated row and column one-hots, without materialising them: the observation stays
  2 numbers on a 50x50 map, and stepping writes 2 numbers per agent.
* ``"onehot"``: that concatenation itself, a row one-hot followed by a column one-hot
  (``H + W`` floats, 100 on 50x50: linear in the map's side, not its area), for plain MLPs.

``labelling`` picks the labelling function (``env.labelling``): ``"gated"`` (default, the
original code's: events only at their stage of the task) or ``"physical"`` (the seed paper's
implementation: events on every physical change); see ``deeprm.envs.dynamics``.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from deeprm.envs.dynamics import DEFAULT_SYNC_PROB, check_labelling, make_dynamics
from deeprm.envs.grid import DEFAULT_SLIP, N_ACTIONS
from deeprm.envs.layout import GridMap

DEFAULT_MAX_STEPS = 1000  # the original's episode cap
OBS_MODES = ("position", "onehot")


class GridEnvBase(EnvBase):
    """Common constructor, seeding, specs and partial-reset handling."""

    def __init__(
        self,
        gridmap: GridMap,
        agent: int | None,
        batch_size: int,
        *,
        device: torch.device | str = "cpu",
        slip: float = DEFAULT_SLIP,
        sync_prob: float = DEFAULT_SYNC_PROB,
        max_steps: int = DEFAULT_MAX_STEPS,
        obs_mode: str = "position",
        labelling: str = "gated",
        seed: int | None = None,
    ) -> None:
        if int(batch_size) < 1:
            raise ValueError(f"batch_size must be >= 1, got {batch_size}")
        if int(max_steps) < 1:
            raise ValueError(f"max_steps must be >= 1, got {max_steps}")
        if obs_mode not in OBS_MODES:
            raise ValueError(f"obs_mode must be one of {', '.join(OBS_MODES)}, got {obs_mode!r}")
        check_labelling(labelling)
        super().__init__(device=device, batch_size=torch.Size([int(batch_size)]))
        self.map = gridmap
        self.max_steps = int(max_steps)
        self.obs_mode = obs_mode
        self.labelling = labelling
        self.reference = make_dynamics(
            gridmap, agent, slip=slip, sync_prob=sync_prob, labelling=labelling,
            device=self.device,
        )
        self.propositions: tuple[str, ...] = self.reference.propositions
        g = self.grid = self.reference.grid
        if obs_mode == "position":
            self._obs_of_cell = g.positions(torch.arange(g.height * g.width, device=self.device))
        else:
            eye_r = torch.eye(g.height, device=self.device)
            eye_c = torch.eye(g.width, device=self.device)
            self._obs_of_cell = torch.cat([eye_r[g.rows], eye_c[g.cols]], dim=-1)  # [H*W, H+W]
        self.rng = torch.Generator(device=self.device)
        self.set_seed(int(torch.randint(0, 2**62, ()).item()) if seed is None else seed)

    @property
    def obs_dim(self) -> int:
        """Size of the last dimension of ``observation``."""
        return 2 if self.obs_mode == "position" else self.grid.height + self.grid.width

    def _set_seed(self, seed: int | None) -> None:
        self.rng.manual_seed(0 if seed is None else int(seed))

    def _uniforms(self, *shape: int) -> torch.Tensor:
        return torch.rand(shape, generator=self.rng, device=self.device)

    # -- specs -----------------------------------------------------------------------------
    def _agent_specs(self, shape: tuple[int, ...]) -> tuple[Composite, Categorical, Unbounded]:
        """Observation composite, action and reward specs for agents of batch ``shape``."""
        dev, g = self.device, self.grid
        if self.obs_mode == "position":
            hi = torch.tensor([g.height - 1, g.width - 1], device=dev).expand(*shape, 2)
            spec = Bounded(torch.zeros_like(hi), hi, (*shape, 2), dtype=torch.long, device=dev)
        else:
            spec = Bounded(0.0, 1.0, (*shape, self.obs_dim), device=dev)
        obs = Composite(observation=spec, shape=shape, device=dev)
        act = Categorical(N_ACTIONS, shape, dtype=torch.long, device=dev)
        return obs, act, Unbounded((*shape, 1), device=dev)

    def _common_state_specs(self) -> dict:
        b, dev = self.batch_size, self.device
        return dict(
            step_count=Bounded(0, self.max_steps, (*b, 1), dtype=torch.long, device=dev),
            label=Unbounded((*b,), dtype=torch.long, device=dev),
        )

    def _set_done_spec(self) -> None:
        b, dev = self.batch_size, self.device
        flag = dict(n=2, shape=(*b, 1), dtype=torch.bool, device=dev)
        self.done_spec = Composite(
            done=Categorical(**flag), terminated=Categorical(**flag),
            truncated=Categorical(**flag), shape=b, device=dev,
        )

    # -- helpers ---------------------------------------------------------------------------
    def _reset_mask(self, tensordict: TensorDictBase | None) -> torch.Tensor | None:
        """``[B]`` bool of entries to reset, or None to reset all."""
        if tensordict is None or "step_count" not in tensordict:
            return None
        mask = tensordict.get("_reset", None)
        return None if mask is None else mask.reshape(self.batch_size)

    @classmethod
    def _complete_done(cls, done_spec: Composite, data: TensorDictBase) -> TensorDictBase:
        """Our ``_step`` always writes done, terminated and truncated in their spec's shape,
        so TorchRL's generic completion of missing done keys (a per-step Python loop over the
        spec) is skipped; other data goes the generic way."""
        if "truncated" in data and "terminated" in data and "done" in data:
            return data
        return super()._complete_done(done_spec, data)

    def _done_entries(self, terminated: torch.Tensor, step_count: torch.Tensor) -> dict:
        """``truncated`` marks the step limit (also when the task ended on that very step, as
        Gymnasium allows); learners bootstrap on ``terminated`` only."""
        truncated = step_count >= self.max_steps
        return {"done": terminated | truncated, "terminated": terminated, "truncated": truncated}

    def _td(self, data: dict) -> TensorDict:
        """Wrap freshly computed tensors (already on ``self.device``, in their spec's shape)
        without TensorDict's per-entry validation, as TorchRL's own hot paths do."""
        return TensorDict._new_unsafe(data, batch_size=self.batch_size, device=self.device)
