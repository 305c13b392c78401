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
        self.data: TensorDict | None = None  # [N, capacity], allocated on the first extend
        self.cursor, self.size = 0, 0

    def __len__(self) -> int:
        return self.size

    def extend(self, batch: TensorDict) -> None:
        """Add ``batch [N, B]`` (B transitions of each agent)."""
        b = batch.batch_size[1]
        if self.data is None:
            self.data = batch.apply(lambda t: torch.zeros(
                (self.n_agents, self.capacity, *t.shape[2:]), dtype=t.dtype,
                device=self.device), batch_size=[self.n_agents, self.capacity])
        pos = (self.cursor + torch.arange(b, device=self.device)) % self.capacity
        self.data[:, pos] = batch
        self.cursor = (self.cursor + b) % self.capacity
        self.size = min(self.size + b, self.capacity)

    def sample(self, batch_size: int, gen: torch.Generator) -> TensorDict:
        """``[N, batch_size]``: each agent's own uniform sample of its transitions."""
        idx = torch.randint(0, self.size, (self.n_agents, batch_size), generator=gen,
                            device=gen.device).to(self.device)
        agents = torch.arange(self.n_agents, device=self.device)[:, None]
        return self.data[agents, idx]

    def state_dict(self) -> dict:
        data = None if self.data is None else self.data[:, : self.size].to_dict()
        return {"data": data, "cursor": self.cursor, "size": self.size,
                "capacity": self.capacity}

    def load_state_dict(self, state: dict) -> None:
        self.cursor, self.size = int(state["cursor"]), int(state["size"])
        if state["data"] is None:
            self.data = None
            return
        part = TensorDict(state["data"], batch_size=[self.n_agents, self.size])
        self.data = part.apply(lambda t: torch.zeros(
            (self.n_agents, self.capacity, *t.shape[2:]), dtype=t.dtype, device=self.device),
            batch_size=[self.n_agents, self.capacity])
        self.data[:, : self.size] = part
