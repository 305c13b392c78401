"""A team's reward machines as one padded tensor, so that all N agents step in one op.

Agent i's RM (a :class:`~deeprm.rm.tensor.TensorRM` over its own alphabet, |U_i| states)
becomes the slice ``next[i]`` of one table ``next [N, U, L]``: ``U >= max_i |U_i|`` (the
team's state capacity: padding rows u >= |U_i| map to themselves and are never used) and
``L = 2^max_i |alphabet_i|`` (agent i's labels are bitmasks over its own alphabet, so only
the first ``2^|alphabet_i|`` columns of its slice are read). Then for ``u, label [N, ...]``

    delta_u(u, L) = next.flatten()[(i U + u) L + label]
    delta_r(u, u') = [u' = uA_i and u != uA_i]

which is what N separate ``TensorRM.step`` calls give, in one gather. ``valid [N, U]``
marks the states that have a Q-function (u < |U_i| and u != uA_i): QRM's loss and the
tabular update are masked with it.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch

from deeprm.rm.errors import RMError
from deeprm.rm.potential import potential
from deeprm.rm.tensor import TensorRM

MAX_TEAM_TABLE = 1 << 24  # entries of next [N, U, L]; a larger team alphabet is refused


class TeamRM:
    """N agents' RMs padded into one table (see the module docstring)."""

    def __init__(self, rms: Sequence[TensorRM], capacity: int = 0,
                 device: torch.device | str = "cpu", shaping_gamma: float | None = None,
                 shaping_potential: str = "value") -> None:
        """``shaping_gamma``: also hold each state's potential Phi(u) for that discount
        (:mod:`deeprm.rm.potential`, of kind ``shaping_potential``), ``potential [N, U]``;
        None: no shaping."""
        if not rms:
            raise RMError("TeamRM needs at least one RM")
        self.rms = tuple(rms)
        self.n_agents = n = len(self.rms)
        self.capacity = u_cap = max(int(capacity), max(r.n_states for r in self.rms))
        bits = max(len(r.alphabet) for r in self.rms)
        self.n_labels = n_lab = 1 << bits
        if n * u_cap * n_lab > MAX_TEAM_TABLE:
            raise RMError(f"a team table of {n} x {u_cap} x {n_lab} entries is too large "
                          f"(alphabets of up to {bits} propositions)")
        table = torch.arange(u_cap)[None, :, None].repeat(n, 1, n_lab)
        for i, r in enumerate(self.rms):
            labels = torch.arange(1 << len(r.alphabet))
            table[i, : r.n_states, : len(labels)] = r.to("cpu").step_all(labels)[0].T
        self.device = torch.device(device)
        self._flat = table.reshape(-1).to(self.device)
        self.n_states = torch.tensor([r.n_states for r in self.rms], device=self.device)
        self.u0 = torch.tensor([r.u0 for r in self.rms], device=self.device)
        self.uA = torch.tensor([r.uA for r in self.rms], device=self.device)
        states = torch.arange(u_cap, device=self.device)
        self.valid = (states < self.n_states[:, None]) & (states != self.uA[:, None])
        self._base = torch.arange(n, device=self.device) * u_cap  # i U
        self.shaping_gamma, self.shaping_potential = shaping_gamma, shaping_potential
        self.potential: torch.Tensor | None = None
        if shaping_gamma is not None:
            phi = torch.zeros(n, u_cap)
            for i, r in enumerate(self.rms):
                phi[i, : r.n_states] = torch.tensor(potential(r.rm, shaping_potential,
                                                              shaping_gamma))
            self.potential = phi.to(self.device)

    def with_agent(self, i: int, rm: TensorRM) -> TeamRM:
        """The team with agent ``i``'s RM replaced (the capacity never shrinks)."""
        rms = list(self.rms)
        rms[i] = rm
        return TeamRM(rms, self.capacity, self.device, self.shaping_gamma,
                      self.shaping_potential)

    def step(self, u: torch.Tensor, label: torch.Tensor
             ) -> tuple[torch.Tensor, torch.Tensor]:
        """``(delta_u(u, L), delta_r(u, u'))`` for ``u, label [N, ...]`` (agent first)."""
        base = self._base.reshape(-1, *([1] * (u.dim() - 1)))
        u_next = self._flat[(base + u) * self.n_labels + label]
        return u_next, self._reward(u, u_next)

    def step_all(self, label: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The step from every state u < capacity: ``(u_next, r)``, each ``[N, ..., U]``."""
        shape = (-1, *([1] * label.dim()))
        states = torch.arange(self.capacity, device=label.device)
        rows = self._base.reshape(shape) + states  # [N, 1.., U]
        u_next = self._flat[rows * self.n_labels + label[..., None]]
        return u_next, self._reward(states, u_next)

    def phi(self, u: torch.Tensor) -> torch.Tensor:
        """Phi_i(u) for ``u [N, ...]`` (agent first); requires ``shaping_gamma``."""
        base = self._base.reshape(-1, *([1] * (u.dim() - 1)))
        return self.potential.reshape(-1)[base + u]

    def _reward(self, u: torch.Tensor, u_next: torch.Tensor) -> torch.Tensor:
        ua = self.uA.reshape(-1, *([1] * (u_next.dim() - 1)))
        return ((u_next == ua) & (u != ua)).to(torch.float32)

    def final(self, u: torch.Tensor) -> torch.Tensor:
        """Whether each ``u [N, ...]`` is its agent's uA."""
        return u == self.uA.reshape(-1, *([1] * (u.dim() - 1)))

    def __repr__(self) -> str:
        return (f"TeamRM(agents={self.n_agents}, states={self.n_states.tolist()}, "
                f"capacity={self.capacity}, labels={self.n_labels})")
