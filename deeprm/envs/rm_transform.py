"""The reward machine as a TorchRL transform: any env that labels its steps gets RM rewards.

    env = TransformedEnv(base_env, RewardMachineTransform(rm))

The base env's tensordict carries ``label``: an int64 bitmask over ``env.propositions`` (or
over ``propositions=`` given here), bit k set exactly when proposition k holds. The RM's
propositions are matched to those by name. The transform adds:

* ``rm_state``: the index of the current RM state u in ``rm.states`` (u0 after a reset);
* on each step, ``("next", "rm_state")`` = the index of delta_u(u, L) and
  ``("next", "reward")`` = delta_r(u, u') (1.0 exactly on entering uA; the env's own reward
  moves to ``("next", "env_reward")``);
* ``terminated`` (and ``done``) set on reaching uA, and ``rm_counterexample`` when uA is
  reached while the env's own task is not done (the trace is an incomplete example that
  the RM accepts: paper, Sec. 3.2).

A ``done`` proposition that the env does not label is the env's own ``terminated`` flag, so
the no-RM baseline is the ordinary RM ``u0 -done-> uA``.

The transform keeps each env's trace since its reset (the non-empty labels, which are the
only ones that can move an RM) as tensors. :meth:`set_rm` switches to another RM and
recomputes every running env's state by traversing its trace, as Algorithm 1 does after a
relearn; so the current states live here, not only in the caller's tensordict.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import TensorDictBase
from torchrl.data import Categorical, Composite, Unbounded
from torchrl.envs.transforms import Transform

from deeprm.envs.grid import DONE
from deeprm.envs.team_tracker import alphabet
from deeprm.rm import RewardMachine
from deeprm.rm.errors import RMError
from deeprm.rm.tensor import TensorRM, bits_to_label

__all__ = ["DONE", "RewardMachineTransform"]


class RewardMachineTransform(Transform):
    """Track ``rm`` over a batched env's labels; see the module docstring."""

    def __init__(self, rm: RewardMachine, propositions: Sequence[str] | None = None, *,
                 label_key: str = "label", rm_state_key: str = "rm_state",
                 counterexample_key: str = "rm_counterexample",
                 env_reward_key: str = "env_reward", rewards: bool = True,
                 terminates: bool = True) -> None:
        """``rewards=False`` leaves the env's reward as it is and ``terminates=False`` its
        ``terminated`` and ``done``: the transform then only tracks (as each agent's RM
        in a team evaluation, where the team env's end is the episode's)."""
        super().__init__(in_keys=[label_key], out_keys=[rm_state_key])
        self.rm = rm
        self.label_key, self.rm_state_key = label_key, rm_state_key
        self.counterexample_key, self.env_reward_key = counterexample_key, env_reward_key
        self.rewards, self.terminates = rewards, terminates
        self._given = None if propositions is None else tuple(propositions)
        self._trm: TensorRM | None = None
        self._done_bit: int | None = None
        self._u: torch.Tensor | None = None  # [n] current state index of each env
        self._trace = torch.zeros(0, 0, dtype=torch.long)  # [n, capacity] label bitmasks
        self._len = torch.zeros(0, dtype=torch.long)  # [n] labels in each trace

    # -- the alphabet and the tensor RM ---------------------------------------------------
    @property
    def propositions(self) -> tuple[str, ...]:
        """The env's label alphabet (``propositions=`` or ``env.propositions``)."""
        if self._given is not None:
            return self._given
        env = self.parent.base_env if self.parent is not None else None
        props = getattr(env, "propositions", None)
        if props is None:
            raise RMError("RewardMachineTransform: the env has no `propositions` attribute; "
                          "pass propositions=[...] (the names of the label's bits)")
        return tuple(props)

    @property
    def alphabet(self) -> tuple[str, ...]:
        """The label bits the RM reads: the env's propositions, then ``done`` if the RM
        uses it and the env does not label it."""
        return alphabet(self.rm, self.propositions)

    @property
    def tensor_rm(self) -> TensorRM:
        if self._trm is None:
            alphabet = self.alphabet
            unknown = sorted(set(self.rm.propositions) - set(alphabet))
            if unknown:
                raise RMError(f"RewardMachineTransform: the RM's proposition(s) "
                              f"{', '.join(unknown)} are not among the env's "
                              f"({' '.join(alphabet)})")
            device = self.parent.device if self.parent is not None else None
            self._trm = TensorRM(self.rm, alphabet, device=device or "cpu")
            # the bit of "done" where the RM reads the env's own end (else None)
            n = len(self.propositions)
            self._done_bit = n if len(alphabet) > n else None
        return self._trm

    def with_done(self, label: torch.Tensor, done: torch.Tensor) -> torch.Tensor:
        """``label`` with the ``done`` bit set where ``done``, if the RM reads ``done``
        (what the transform steps the RM on; replayed labels need it too)."""
        if self._trm is None:
            self.tensor_rm  # noqa: B018 - builds the tensor RM and its done bit
        if self._done_bit is None:
            return label
        return label | (done.reshape(label.shape).long() << self._done_bit)

    def set_rm(self, rm: RewardMachine) -> None:
        """Switch to ``rm`` and recompute every running env's state from its trace."""
        self.rm, self._trm = rm, None
        trm = self.tensor_rm
        if self._u is None:
            return
        u = torch.full_like(self._u, trm.u0)
        for t in range(int(self._len.max()) if len(self._len) else 0):
            moved, _ = trm.step(u, self._trace[:, t])
            u = torch.where(t < self._len, moved, u)
        self._u = u

    # -- state ------------------------------------------------------------------------------
    @property
    def rm_state(self) -> torch.Tensor | None:
        """The current RM state index of every env (flattened batch), None before a reset."""
        return self._u

    def trace(self, env: int) -> tuple[frozenset[str], ...]:
        """Env ``env``'s trace since its reset (its non-empty labels, as proposition sets)."""
        bits = self._trace[env, : int(self._len[env])].tolist()
        return tuple(bits_to_label(b, self.tensor_rm.alphabet) for b in bits)

    def state(self) -> dict[str, torch.Tensor | None]:
        """The running envs' RM states and traces, for a checkpoint."""
        return {"u": self._u, "trace": self._trace, "len": self._len}

    def load_state(self, state: dict) -> None:
        """Restore :meth:`state` (the RM itself is restored with :meth:`set_rm`)."""
        self._u, self._trace, self._len = state["u"], state["trace"], state["len"]

    def _append(self, label: torch.Tensor) -> None:
        """Append each env's label to its trace where it is not empty."""
        nonempty = label != 0
        if not nonempty.any():
            return
        if int(self._len.max()) >= self._trace.shape[1]:  # full: double the capacity
            grown = torch.zeros(len(label), max(16, 2 * self._trace.shape[1]),
                                dtype=torch.long, device=label.device)
            grown[:, : self._trace.shape[1]] = self._trace
            self._trace = grown
        rows = nonempty.nonzero()[:, 0]
        self._trace[rows, self._len[rows]] = label[rows]
        self._len = self._len + nonempty.long()

    # -- TorchRL ------------------------------------------------------------------------------
    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase
               ) -> TensorDictBase:
        shape = tensordict_reset.batch_size
        n, device = max(1, shape.numel()), tensordict_reset.device
        trm = self.tensor_rm
        reset = tensordict.get("_reset", None) if tensordict is not None else None
        if self._u is None or reset is None or len(self._u) != n:
            self._u = torch.full((n,), trm.u0, dtype=torch.long, device=device)
            self._len = torch.zeros(n, dtype=torch.long, device=device)
            self._trace = torch.zeros(n, 0, dtype=torch.long, device=device)
        else:
            mask = reset.reshape(n, -1).any(-1)
            self._u = torch.where(mask, trm.u0, self._u)
            self._len = torch.where(mask, 0, self._len)
        tensordict_reset.set(self.rm_state_key, self._u.reshape(shape))
        flag = torch.zeros((*shape, 1), dtype=torch.bool, device=device)
        tensordict_reset.set(self.counterexample_key, flag)
        if self.rewards:
            tensordict_reset.set(self.env_reward_key, flag.to(torch.float32))
        return tensordict_reset

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase
              ) -> TensorDictBase:
        shape = next_tensordict.batch_size
        n = max(1, shape.numel())
        trm = self.tensor_rm
        env_done = next_tensordict.get("terminated").reshape(n)
        label = self.with_done(next_tensordict.get(self.label_key).reshape(n).long(), env_done)
        u_next, reward = trm.step(self._u, label)
        self._append(label)
        final = u_next == trm.uA
        if self.rewards:
            if next_tensordict.get("reward", None) is not None:
                next_tensordict.set(self.env_reward_key, next_tensordict.get("reward"))
            next_tensordict.set("reward", reward.reshape(*shape, 1))
        next_tensordict.set(self.rm_state_key, u_next.reshape(shape))
        next_tensordict.set(self.counterexample_key, (final & ~env_done).reshape(*shape, 1))
        if self.terminates:
            final = final.reshape(*shape, 1)
            next_tensordict.set("terminated", next_tensordict.get("terminated") | final)
            next_tensordict.set("done", next_tensordict.get("done") | final)
        self._u = u_next
        return next_tensordict

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        shape, device = observation_spec.shape, observation_spec.device
        observation_spec[self.rm_state_key] = Unbounded(shape, dtype=torch.long, device=device)
        observation_spec[self.counterexample_key] = Categorical(2, (*shape, 1),
                                                                dtype=torch.bool,
                                                                device=device)
        if self.rewards:
            observation_spec[self.env_reward_key] = Unbounded((*shape, 1),
                                                              dtype=torch.float32,
                                                              device=device)
        return observation_spec

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        raise RuntimeError("RewardMachineTransform tracks an env's episodes: use it in a "
                           "TransformedEnv, not on stored data")
