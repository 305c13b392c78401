"""Rendezvous dynamics and labelling (Neary et al. 2021), team and isolated.

Team task: all N agents stand on the rendezvous cell W at the same time, then each goes
to its own goal; team reward 1 when the last goal is reached. Events (agent i 1-indexed):
``r{i}`` A_i arrives on W, ``l{i}`` A_i leaves W (both before the rendezvous), ``r`` on
the step after every agent is registered on W (as the original, which fires ``r`` when all
agents were on W before the step, whatever they do during it), ``g{i}`` A_i on its goal
after ``r`` (once).

Isolated env of agent i: while it stays on W, ``r`` fires with probability ``sync_prob``
per step (the simulated teammates have all arrived); the sub-task is done on ``g{i}``.

Two labellings (see ``deeprm.envs.dynamics``). :class:`Team` / :class:`Isolated` are the
``"gated"`` one (the original code's, described above). :class:`PhysicalTeam` /
:class:`PhysicalIsolated` are the ``"physical"`` one (the seed paper's implementation):
``r{i}`` / ``l{i}`` on every arrival on / leave of W and ``g{i}`` on every arrival on its
goal, before or after the rendezvous; ``r`` as in the gated one (team: all were on W before
the step; isolated: a coin while the agent stays on W), once. A_i's part is done on a
``g{i}`` arrival after the rendezvous (``r`` before that step); the team is done when every
agent's part is.
"""

from __future__ import annotations

import torch

from deeprm.envs.grid import DEFAULT_SLIP, GridTensors, StepOut, label_bits, slip_actions
from deeprm.envs.layout import GridMap
from deeprm.tasks import local_propositions, team_propositions


class _Base:
    def __init__(self, m: GridMap, slip: float, device: torch.device | str) -> None:
        if m.task != "rendezvous" or m.rendezvous is None or len(m.goals) != m.n_agents:
            raise ValueError(f"map {m.name!r} is not a rendezvous map")
        self.map = m
        self.grid = GridTensors.build(m, device)
        self.slip = float(slip)
        self.device = torch.device(device)
        self.w = self.grid.cell(m.rendezvous)

    def _move(self, cells: torch.Tensor, actions: torch.Tensor,
              u_slip: torch.Tensor) -> torch.Tensor:
        return self.grid.move[cells, slip_actions(actions, u_slip, self.slip)]


class Team(_Base):
    """All N agents in one grid; label over ``team_propositions('rendezvous', N)``."""

    labelling = "gated"

    def __init__(self, m: GridMap, slip: float = DEFAULT_SLIP, device: torch.device | str = "cpu"):
        super().__init__(m, slip, device)
        n = m.n_agents
        self.n_movers = n
        self.propositions = team_propositions("rendezvous", n)
        self.flag_names = tuple(f"a{i}_on_w" for i in range(1, n + 1)) + ("rendezvous",) + tuple(
            f"a{i}_at_goal" for i in range(1, n + 1)
        )
        self._starts = torch.tensor([self.grid.cell(s) for s in m.starts], device=self.device)
        self._goals = torch.tensor([self.grid.cell(g) for g in m.goals], device=self.device)
        # bit weights of r_i, l_i, r, g_i in the team alphabet: r_i at i, l_i at N+i, r at 2N
        k = torch.arange(n, device=self.device)
        self._w_r, self._w_l, self._w_g = 1 << k, 1 << (n + k), 1 << (2 * n + 1 + k)
        self._bit_r = 1 << (2 * n)

    def initial(self, batch: int) -> tuple[torch.Tensor, torch.Tensor]:
        n = self.n_movers
        cells = self._starts.expand(batch, n).clone()
        flags = torch.zeros(batch, 2 * n + 1, dtype=torch.bool, device=self.device)
        return cells, flags

    def step(self, cells: torch.Tensor, flags: torch.Tensor, actions: torch.Tensor,
             u_slip: torch.Tensor, u_coin: torch.Tensor) -> StepOut:
        del u_coin  # no simulated teammates in the team env
        return self.events(flags, self._move(cells, actions, u_slip))

    def special_cells(self, agent: int) -> tuple[int, ...]:
        """Cells whose occupancy by ``agent`` the events depend on (for compilation)."""
        return (self.w, int(self._goals[agent]))

    def door_flags(self) -> tuple[int | None, ...]:
        return (None,) * self.n_movers

    def events(self, flags: torch.Tensor, new: torch.Tensor) -> StepOut:
        """Label, next flags and team done, given the flags before the step and new cells."""
        n = self.n_movers
        reg, met, reached = flags[:, :n], flags[:, n], flags[:, n + 1 :]
        r = ~met & reg.all(-1)  # everyone was registered on W before this step
        phase = (~met & ~r)[:, None]
        on_w = new == self.w
        r_i, l_i = phase & ~reg & on_w, phase & reg & ~on_w
        g_i = met[:, None] & ~reached & (new == self._goals)
        label = self._label(r_i, l_i, r, g_i)
        new_reached = reached | g_i
        new_flags = torch.cat([(reg | r_i) & ~l_i, (met | r)[:, None], new_reached], -1)
        return StepOut(new, new_flags, label, new_reached.all(-1))

    def _label(self, r_i: torch.Tensor, l_i: torch.Tensor, r: torch.Tensor,
               g_i: torch.Tensor) -> torch.Tensor:
        """The team bitmask of ``[B, N]`` events ``r_i``, ``l_i``, ``g_i`` and ``[B]`` ``r``."""
        return (
            (r_i.long() * self._w_r).sum(-1)
            | (l_i.long() * self._w_l).sum(-1)
            | (g_i.long() * self._w_g).sum(-1)
            | (r.long() * self._bit_r)
        )


class Isolated(_Base):
    """Agent ``agent`` alone; label over its local ``(r_i, l_i, r, g_i)``."""

    n_movers = 1
    flag_names: tuple[str, ...] = ("on_w", "rendezvous", "at_goal")
    labelling = "gated"

    def __init__(
        self,
        m: GridMap,
        agent: int,
        slip: float = DEFAULT_SLIP,
        sync_prob: float = 0.3,
        device: torch.device | str = "cpu",
    ):
        super().__init__(m, slip, device)
        self.agent = agent
        self.sync_prob = float(sync_prob)
        self.propositions = local_propositions("rendezvous", m.n_agents, agent)
        self._start = self.grid.cell(m.starts[agent])
        self.goal = self.grid.cell(m.goals[agent])

    def initial(self, batch: int) -> tuple[torch.Tensor, torch.Tensor]:
        cells = torch.full((batch, 1), self._start, dtype=torch.long, device=self.device)
        return cells, torch.zeros(batch, 3, dtype=torch.bool, device=self.device)

    def step(self, cells: torch.Tensor, flags: torch.Tensor, actions: torch.Tensor,
             u_slip: torch.Tensor, u_coin: torch.Tensor) -> StepOut:
        new = self._move(cells, actions, u_slip)
        reg, met, reached = flags.unbind(-1)
        on_w = new[:, 0] == self.w
        r_i, l_i = ~met & ~reg & on_w, ~met & reg & ~on_w
        r = ~met & reg & on_w & (u_coin < self.sync_prob)  # stayed on W: teammates arrive
        g = met & ~reached & (new[:, 0] == self.goal)
        new_flags = torch.stack([(reg | r_i) & ~l_i, met | r, reached | g], -1)
        return StepOut(new, new_flags, label_bits([r_i, l_i, r, g]), g)


class PhysicalTeam(Team):
    """:class:`Team` with physical labels. Flags: who stands on W, the rendezvous, who has
    reached its goal after it, who stands on its goal."""

    labelling = "physical"

    def __init__(self, m: GridMap, slip: float = DEFAULT_SLIP, device: torch.device | str = "cpu"):
        super().__init__(m, slip, device)
        r = range(1, self.n_movers + 1)
        self.flag_names = tuple(f"a{i}_on_w" for i in r) + ("rendezvous",) + tuple(
            f"a{i}_reached" for i in r) + tuple(f"a{i}_on_goal" for i in r)

    def initial(self, batch: int) -> tuple[torch.Tensor, torch.Tensor]:
        n = self.n_movers
        cells = self._starts.expand(batch, n).clone()
        progress = torch.zeros(batch, n + 1, dtype=torch.bool, device=self.device)
        return cells, torch.cat([cells == self.w, progress, cells == self._goals], -1)

    def events(self, flags: torch.Tensor, new: torch.Tensor) -> StepOut:
        """Label, next flags and team done, given the flags before the step and new cells."""
        n = self.n_movers
        on_w, met = flags[:, :n], flags[:, n]
        reached, on_goal = flags[:, n + 1 : 2 * n + 1], flags[:, 2 * n + 1 :]
        r = ~met & on_w.all(-1)  # everyone was on W before this step
        now_w, now_goal = new == self.w, new == self._goals
        r_i, l_i, g_i = ~on_w & now_w, on_w & ~now_w, ~on_goal & now_goal
        new_reached = reached | (g_i & met[:, None])
        new_flags = torch.cat([now_w, (met | r)[:, None], new_reached, now_goal], -1)
        return StepOut(new, new_flags, self._label(r_i, l_i, r, g_i), new_reached.all(-1))


class PhysicalIsolated(Isolated):
    """:class:`Isolated` with physical labels. Flags: on W, the rendezvous, on its goal."""

    flag_names = ("on_w", "rendezvous", "on_goal")
    labelling = "physical"

    def initial(self, batch: int) -> tuple[torch.Tensor, torch.Tensor]:
        cells, flags = super().initial(batch)
        flags[:, 0], flags[:, 2] = cells[:, 0] == self.w, cells[:, 0] == self.goal
        return cells, flags

    def step(self, cells: torch.Tensor, flags: torch.Tensor, actions: torch.Tensor,
             u_slip: torch.Tensor, u_coin: torch.Tensor) -> StepOut:
        new = self._move(cells, actions, u_slip)
        on_w, met, on_goal = flags.unbind(-1)
        now_w, now_goal = new[:, 0] == self.w, new[:, 0] == self.goal
        r_i, l_i, g = ~on_w & now_w, on_w & ~now_w, ~on_goal & now_goal
        r = ~met & on_w & now_w & (u_coin < self.sync_prob)  # stayed on W: teammates arrive
        new_flags = torch.stack([now_w, met | r, now_goal], -1)
        return StepOut(new, new_flags, label_bits([r_i, l_i, r, g]), g & met)
