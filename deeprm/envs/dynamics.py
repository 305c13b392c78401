"""The common interface of the pure batched task dynamics.

A ``Dynamics`` object holds a map's constant tensors and steps a batch of environments:

    cells, flags = dyn.initial(batch)
    out = dyn.step(cells, flags, actions, u_slip, u_coin)

* ``cells``: ``[B, N]`` flat cell index of each moving agent (``N`` = all agents in the team
  env, 1 in an isolated env); ``flags``: ``[B, F]`` bool progress flags (buttons pressed,
  who is registered on the red button / the rendezvous cell, ...), named by ``flag_names``.
* ``actions``: ``[B, N]`` intended actions; ``u_slip``: ``[B, N]`` and ``u_coin``: ``[B]``
  uniforms in [0, 1) (slip and the simulated teammates' coin). Passing the noise in keeps
  ``step`` a pure function: the same inputs give the same outputs.
* ``StepOut.label``: ``[B]`` int64 bitmask over ``dyn.propositions``; ``done``: ``[B]`` bool
  (team: the team task is complete; isolated: the agent's own sub-task is complete).

Events are gated by the environment's own progress flags, never by an RM: the RM is what
the agents learn (see shared spec, "Each event fires once, when it happens").
"""

from __future__ import annotations

from typing import NamedTuple, Protocol

import torch

from deeprm.envs.grid import DEFAULT_SLIP
from deeprm.envs.layout import GridMap

DEFAULT_SYNC_PROB = 0.3  # simulated teammates' events fire w.p. 0.3 per step (spec)


class StepOut(NamedTuple):
    cells: torch.Tensor  # [B, N] long
    flags: torch.Tensor  # [B, F] bool
    label: torch.Tensor  # [B] long bitmask
    done: torch.Tensor  # [B] bool


class Dynamics(Protocol):
    propositions: tuple[str, ...]
    flag_names: tuple[str, ...]
    n_movers: int

    def initial(self, batch: int) -> tuple[torch.Tensor, torch.Tensor]: ...

    def step(
        self,
        cells: torch.Tensor,
        flags: torch.Tensor,
        actions: torch.Tensor,
        u_slip: torch.Tensor,
        u_coin: torch.Tensor,
    ) -> StepOut: ...


def label_bits(events: list[torch.Tensor]) -> torch.Tensor:
    """Stack ``[B]`` bool event tensors (in proposition order) into one ``[B]`` bitmask."""
    out = events[0].long()
    for k, ev in enumerate(events[1:], start=1):
        out = out | (ev.long() << k)
    return out


def make_dynamics(
    m: GridMap,
    agent: int | None = None,
    *,
    slip: float = DEFAULT_SLIP,
    sync_prob: float = DEFAULT_SYNC_PROB,
    device: torch.device | str = "cpu",
) -> Dynamics:
    """Team dynamics (``agent=None``) or agent ``agent``'s isolated dynamics for map ``m``."""
    if not 0.0 <= slip < 1.0:
        raise ValueError(f"slip must be in [0, 1), got {slip}")
    if not 0.0 <= sync_prob <= 1.0:
        raise ValueError(f"sync_prob must be in [0, 1], got {sync_prob}")
    if agent is not None and not 0 <= agent < m.n_agents:
        raise ValueError(f"agent {agent} out of range: map {m.name!r} has {m.n_agents} agents")
    if m.task == "three-buttons":
        from deeprm.envs import three_buttons as mod
    elif m.task == "rendezvous":
        from deeprm.envs import rendezvous as mod  # type: ignore[no-redef]
    else:
        raise ValueError(f"unknown task {m.task!r} in map {m.name!r}")
    if agent is None:
        return mod.Team(m, slip=slip, device=device)
    return mod.Isolated(m, agent, slip=slip, sync_prob=sync_prob, device=device)
