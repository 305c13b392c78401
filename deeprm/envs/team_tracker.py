"""Every agent's RM tracked over its ``[N, B]`` isolated envs in one tensor op per step.

What :class:`~deeprm.envs.rm_transform.RewardMachineTransform` does for one agent's env,
for the whole team at once: agent i's RM steps on its own labels (with the ``done`` bit
where its RM reads the env's own end: the ``--rm none`` RM u0 -done-> uA), all through one
:class:`~deeprm.rm.team_tensor.TeamRM` gather; each env's trace since its reset (its
non-empty labels, the only ones that move an RM) is kept as tensors ``[N, B, capacity]``;
:meth:`set_rm` replaces one agent's RM and recomputes the states of that agent's running
envs from their traces (Algorithm 1 after a relearn). Python work is left to where an
episode ends (:meth:`trace`) or an RM changes.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch

from deeprm.envs.grid import DONE
from deeprm.rm import RewardMachine
from deeprm.rm.errors import RMError
from deeprm.rm.team_tensor import TeamRM
from deeprm.rm.tensor import TensorRM, bits_to_label


def alphabet(rm: RewardMachine, propositions: Sequence[str]) -> tuple[str, ...]:
    """The label bits ``rm`` reads from an env labelling ``propositions``: those, then
    ``done`` if the RM uses it and the env does not label it."""
    props = tuple(propositions)
    return (*props, DONE) if DONE in rm.propositions and DONE not in props else props


class TeamRMTracker:
    """Agent i's RM ``rms[i]`` over labels of ``propositions[i]``, ``n_envs`` envs each."""

    def __init__(self, rms: Sequence[RewardMachine], propositions: Sequence[Sequence[str]],
                 n_envs: int, device: torch.device | str = "cpu") -> None:
        self.device = torch.device(device)
        self.propositions = [tuple(p) for p in propositions]
        self.rms: list[RewardMachine] = []
        self.trms: list[TensorRM] = []
        for i, rm in enumerate(rms):
            self.rms.append(rm)
            self.trms.append(self._tensor_rm(i, rm))
        self.team = TeamRM(self.trms, device=self.device)
        self._done_bit = torch.full((len(self.rms),), -1, device=self.device)
        for i in range(len(self.rms)):
            self._set_done_bit(i)
        n = len(self.rms)
        self.u = self.team.u0[:, None].expand(n, int(n_envs)).clone()
        self._len = torch.zeros(n, int(n_envs), dtype=torch.long, device=self.device)
        self._trace = torch.zeros(n, int(n_envs), 16, dtype=torch.long, device=self.device)
        self._room = 16  # steps that surely fit before the traces must be measured

    def _tensor_rm(self, i: int, rm: RewardMachine) -> TensorRM:
        alpha = alphabet(rm, self.propositions[i])
        unknown = sorted(set(rm.propositions) - set(alpha))
        if unknown:
            raise RMError(f"agent {i + 1}'s RM reads {', '.join(unknown)}, which its env "
                          f"does not label ({' '.join(alpha)})")
        return TensorRM(rm, alpha, device=self.device)

    def _set_done_bit(self, i: int) -> None:
        """Where agent ``i``'s RM reads the env's own end: the bit after its propositions
        (-1: its RM has no ``done``)."""
        n = len(self.propositions[i])
        self._done_bit[i] = n if len(self.trms[i].alphabet) > n else -1
        self._reads_done = bool((self._done_bit >= 0).any())

    # -- stepping ---------------------------------------------------------------------------
    def with_done(self, label: torch.Tensor, done: torch.Tensor) -> torch.Tensor:
        """``label [N, ...]`` with the ``done`` bit set where ``done``, for the agents whose
        RM reads it (what the RM steps on; replayed labels need it too)."""
        if not self._reads_done:
            return label
        bit = self._done_bit.reshape(-1, *([1] * (label.dim() - 1)))
        return torch.where(bit >= 0, label | (done.long() << bit.clamp(min=0)), label)

    def step(self, label: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Step every env's RM on ``label [N, B]`` (already :meth:`with_done`), extend the
        traces; ``(u', reward)``. The new states are also kept in :attr:`u`."""
        u_next, reward = self.team.step(self.u, label)
        self._append(label)
        self.u = u_next
        return u_next, reward

    def _append(self, label: torch.Tensor) -> None:
        if self._room <= 0:  # the traces may be full: measure, and double if they are
            longest, cap = int(self._len.max()), self._trace.shape[-1]
            if longest + 16 > cap:
                grown = torch.zeros(*self._trace.shape[:2], 2 * cap, dtype=torch.long,
                                    device=self.device)
                grown[..., :cap] = self._trace
                self._trace, cap = grown, 2 * cap
            self._room = cap - longest
        # written at every env's next slot; an empty label does not advance its trace
        self._trace.scatter_(2, self._len[..., None], label[..., None])
        self._len += label != 0
        self._room -= 1

    def reset(self, mask: torch.Tensor) -> None:
        """Start the envs where ``mask [N, B]`` is set afresh: u0, empty traces."""
        self.u = torch.where(mask, self.team.u0[:, None], self.u)
        self._len = torch.where(mask, 0, self._len)

    def set_rm(self, i: int, rm: RewardMachine) -> None:
        """Switch agent ``i`` to ``rm``; its running envs' states are recomputed from their
        traces."""
        trm = self._tensor_rm(i, rm)
        self.rms[i], self.trms[i] = rm, trm
        self.team = self.team.with_agent(i, trm)
        self._set_done_bit(i)
        lens = self._len[i]
        u = torch.full_like(lens, trm.u0)
        for t in range(int(lens.max()) if lens.numel() else 0):
            moved, _ = trm.step(u, self._trace[i, :, t])
            u = torch.where(t < lens, moved, u)
        self.u[i] = u

    # -- reading ----------------------------------------------------------------------------
    def trace(self, i: int, env: int) -> tuple[frozenset[str], ...]:
        """Agent ``i``'s env ``env``: its trace since its reset, as proposition sets."""
        bits = self._trace[i, env, : int(self._len[i, env])].tolist()
        names = self.trms[i].alphabet
        return tuple(bits_to_label(b, names) for b in bits)

    def state(self) -> dict[str, torch.Tensor]:
        """The running envs' RM states and traces, for a checkpoint (the RMs are saved
        by their owners and restored with :meth:`set_rm`)."""
        longest = int(self._len.max()) if self._len.numel() else 0
        return {"u": self.u.clone(), "len": self._len.clone(),
                "trace": self._trace[..., : max(longest, 1)].clone()}

    def load_state(self, state: dict) -> None:
        self.u, self._len = state["u"].clone(), state["len"].clone()
        trace = state["trace"]
        cap = max(16, 2 * trace.shape[-1])
        self._trace = torch.zeros(*trace.shape[:2], cap, dtype=torch.long, device=self.device)
        self._trace[..., : trace.shape[-1]] = trace
        self._room = 0
