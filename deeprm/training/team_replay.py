"""One replay for the team: a ring of ``[N, capacity]`` labelled transitions.

Every iteration adds B transitions of every agent, so the agents' replays always hold the
same number of transitions and one storage with an agent axis serves them all. A sample
draws, for each agent independently, ``batch_size`` uniform indices into its own row and
gathers all agents' batches in one indexing op per key: the cost does not grow with the
number of agents' calls, and no sample crosses agents. What is stored is what
:class:`~deeprm.training.qlearners.DeepQ` stores (observation, action, label, terminated,
next observation; n-step transitions add ``steps``): labels, not RM states, so the replay
stays valid when an agent's RM is relearnt.

TorchRL's ``TensorDictReplayBuffer`` draws one index set for its whole storage; a team
needs one per agent, and its per-call bookkeeping was a fifth of a training step.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict


class TeamReplay:
    """``capacity`` transitions per agent, for ``n_agents`` agents."""

    def __init__(self, capacity: int, n_agents: int, device: torch.device | str = "cpu") -> None:
        self.capacity, self.n_agents = int(capacity), int(n_agents)
        self.device = torch.device(device)
        # each key's storage [N, capacity, ...], allocated on the first extend; plain
        # tensors (indexed one by one, then wrapped), as a TensorDict's indexing costs more
        # than the gathers themselves at these sizes
        self._data: dict[tuple[str, ...], torch.Tensor] = {}
        self.cursor, self.size = 0, 0
        self._agents = torch.arange(self.n_agents, device=self.device)[:, None]

    def __len__(self) -> int:
        return self.size

    def extend(self, batch: TensorDict) -> None:
        """Add ``batch [N, B]`` (B transitions of each agent)."""
        b = batch.batch_size[1]
        leaves = {k if isinstance(k, tuple) else (k,): v
                  for k, v in batch.items(include_nested=True, leaves_only=True)}
        if not self._data:
            self._data = {k: torch.zeros((self.n_agents, self.capacity, *v.shape[2:]),
                                         dtype=v.dtype, device=self.device)
                          for k, v in leaves.items()}
        end = self.cursor + b
        if end <= self.capacity:
            for k, v in leaves.items():
                self._data[k][:, self.cursor:end] = v
        else:
            pos = (self.cursor + torch.arange(b, device=self.device)) % self.capacity
            for k, v in leaves.items():
                self._data[k][:, pos] = v
        self.cursor = end % self.capacity
        self.size = min(self.size + b, self.capacity)

    def sample(self, batch_size: int, gen: torch.Generator) -> TensorDict:
        """``[N, batch_size]``: each agent's own uniform sample of its transitions."""
        idx = torch.randint(0, self.size, (self.n_agents, batch_size), generator=gen,
                            device=gen.device).to(self.device)
        return self._wrap({k: t[self._agents, idx] for k, t in self._data.items()},
                          [self.n_agents, batch_size])

    @staticmethod
    def _wrap(leaves: dict[tuple[str, ...], torch.Tensor], shape: list[int]) -> TensorDict:
        nested: dict = {}
        for key, v in leaves.items():
            d = nested
            for part in key[:-1]:
                d = d.setdefault(part, {})
            d[key[-1]] = v

        def build(d: dict) -> TensorDict:
            return TensorDict._new_unsafe(
                {k: build(v) if isinstance(v, dict) else v for k, v in d.items()},
                batch_size=torch.Size(shape))
        return build(nested)

    def stored(self) -> TensorDict:
        """Every stored transition, ``[N, len(self)]``, oldest slot first."""
        return self._wrap({k: t[:, : self.size] for k, t in self._data.items()},
                          [self.n_agents, self.size])

    def state_dict(self) -> dict:
        data = None if not self._data else self.stored().to_dict()
        return {"data": data, "cursor": self.cursor, "size": self.size,
                "capacity": self.capacity}

    def load_state_dict(self, state: dict) -> None:
        self.cursor, self.size = int(state["cursor"]), int(state["size"])
        self._data = {}
        if state["data"] is None:
            return
        part = TensorDict(state["data"], batch_size=[self.n_agents, self.size])
        for k, v in part.items(include_nested=True, leaves_only=True):
            key = k if isinstance(k, tuple) else (k,)
            self._data[key] = torch.zeros((self.n_agents, self.capacity, *v.shape[2:]),
                                          dtype=v.dtype, device=self.device)
            self._data[key][:, : self.size] = v
