"""Counterfactual labels for the simulated teammates' events of an isolated env.

In an isolated env a teammate's event (ThreeButtons ``br``, ``by``, ``bg``; Rendezvous ``r``)
is a coin with probability ``sync_prob``, tossed only when the env's *hidden* progress says
the event is possible (e.g. A1's ``br`` only after yellow). QRM relabels every replayed
transition for every RM state u with the label that was observed; for a u that expects the
teammate's event, transitions collected while the hidden progress made it impossible say
"it never comes", so Q(s, u) learns to wait where the event happened to fire (A1 stays next
to the yellow button instead of walking to the red door).

``teammate_label(cells, new, coin)`` gives the teammate events whose coin came up and whose
condition on the agent's *own* position holds (A2/A3 ``br``: it stayed on red; ``r``: it
stayed on W), ignoring the hidden progress. The counterfactual label of a transition is the
observed label with its teammate bits replaced by these: under the RM state that matches the
true progress both give the same step (that state has an edge for the event exactly when the
event is possible), and under every other u the event arrives as the teammate would send it.
"""

from __future__ import annotations

import torch

from deeprm.envs.dynamics import Dynamics


class TeammateEvents:
    """The simulated teammates' events of isolated dynamics ``dyn`` (see module docstring)."""

    def __init__(self, dyn: Dynamics) -> None:
        props = dyn.propositions
        bit = {p: 1 << k for k, p in enumerate(props)}
        task, agent = dyn.map.task, dyn.agent
        self.always = 0  # events with no condition on the agent's own position
        self.stay = 0  # events that need the agent to stay on ``self.cell``
        self.cell = -1
        if task == "three-buttons":
            if agent == 0:
                self.always = bit["br"]
            else:
                self.always = bit["by" if agent == 1 else "bg"]
                self.stay, self.cell = bit["br"], dyn.red
        else:
            self.stay, self.cell = bit["r"], dyn.w
        self.mask = self.always | self.stay

    def teammate_label(self, cells: torch.Tensor, new: torch.Tensor,
                       coin: torch.Tensor) -> torch.Tensor:
        """``[B]`` bitmask from cells before/after ``[B]`` and the coin ``[B]`` bool."""
        stayed = (cells == self.cell) & (new == self.cell)
        return coin.long() * (self.always | stayed.long() * self.stay)

    def counterfactual(self, label: torch.Tensor, cells: torch.Tensor, new: torch.Tensor,
                       coin: torch.Tensor) -> torch.Tensor:
        """The observed ``label`` with its teammate bits replaced (module docstring)."""
        return (label & ~self.mask) | self.teammate_label(cells, new, coin)
