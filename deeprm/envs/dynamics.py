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

Two labelling functions (``labelling``, :data:`LABELLINGS`); neither puts an RM inside the
environment, the RM is what the agents learn:

* ``"gated"`` (default): as the original code of Neary et al. (2021), each event fires only
  at the stage of the task where it matters (e.g. Rendezvous ``g{i}`` only after the
  rendezvous ``r``; ThreeButtons ``a2br`` only after green and before red). The original
  gates by the true RM state; we gate by the environment's own progress flags, which gives
  the same event sequences (shared spec, "Each event fires once, when it happens").
* ``"physical"``: as the seed paper's own implementation, events fire on the physical change
  (an agent arriving on or leaving a cell, a button being stepped on), whatever the task
  stage; only the sub-task done / team done signals follow the task's real progress. So an
  agent may e.g. reach its goal before the rendezvous: an incomplete trace that ends in the
  goal event, which forces a learnt RM to have structure. Its flags are the progress flags
  plus occupancy flags (who stands on which event cell), which replace the gated mode's
  registrations (e.g. ``a2_on_red``: A2 stands on red, at any stage).
"""

from __future__ import annotations

from typing import Protocol

import torch

from deeprm.envs import rendezvous, three_buttons
from deeprm.envs.grid import DEFAULT_SLIP, StepOut, label_bits
from deeprm.envs.layout import GridMap

__all__ = ["Dynamics", "StepOut", "label_bits", "make_dynamics", "check_labelling", "TASKS",
           "LABELLINGS", "DEFAULT_SYNC_PROB"]

DEFAULT_SYNC_PROB = 0.3  # simulated teammates' events fire w.p. 0.3 per step (spec)
LABELLINGS: tuple[str, ...] = ("gated", "physical")
# a map's task -> the module of its dynamics (Team, Isolated, PhysicalTeam, PhysicalIsolated)
TASKS = {"three-buttons": three_buttons, "rendezvous": rendezvous}


class Dynamics(Protocol):
    propositions: tuple[str, ...]
    flag_names: tuple[str, ...]
    n_movers: int
    labelling: str

    def initial(self, batch: int) -> tuple[torch.Tensor, torch.Tensor]: ...

    def step(
        self,
        cells: torch.Tensor,
        flags: torch.Tensor,
        actions: torch.Tensor,
        u_slip: torch.Tensor,
        u_coin: torch.Tensor,
    ) -> StepOut: ...


def make_dynamics(
    m: GridMap,
    agent: int | None = None,
    *,
    slip: float = DEFAULT_SLIP,
    sync_prob: float = DEFAULT_SYNC_PROB,
    labelling: str = "gated",
    device: torch.device | str = "cpu",
) -> Dynamics:
    """Team dynamics (``agent=None``) or agent ``agent``'s isolated dynamics for map ``m``,
    with the labelling function ``labelling`` (one of :data:`LABELLINGS`)."""
    check_labelling(labelling)
    if not 0.0 <= slip < 1.0:
        raise ValueError(f"slip must be in [0, 1), got {slip}")
    if not 0.0 <= sync_prob <= 1.0:
        raise ValueError(f"sync_prob must be in [0, 1], got {sync_prob}")
    if agent is not None and not 0 <= agent < m.n_agents:
        raise ValueError(f"agent {agent} out of range: map {m.name!r} has {m.n_agents} agents")
    mod = TASKS.get(m.task)
    if mod is None:
        raise ValueError(f"unknown task {m.task!r} in map {m.name!r}; tasks: "
                         f"{', '.join(TASKS)}")
    physical = labelling == "physical"
    if agent is None:
        team = mod.PhysicalTeam if physical else mod.Team
        return team(m, slip=slip, device=device)
    isolated = mod.PhysicalIsolated if physical else mod.Isolated
    return isolated(m, agent, slip=slip, sync_prob=sync_prob, device=device)


def check_labelling(labelling: str) -> str:
    """``labelling`` if it is one of :data:`LABELLINGS`, else a ValueError naming them."""
    if labelling not in LABELLINGS:
        raise ValueError(
            f"unknown labelling {labelling!r}; expected one of {', '.join(LABELLINGS)}"
        )
    return labelling
