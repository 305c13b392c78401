"""ThreeButtons dynamics and labelling (Neary et al. 2021), team and isolated.

Team task: A1 presses yellow (``by``, opens A2's door); A2 presses green (``bg``, opens
A3's door); A2 and A3 stand on red together (``a2br``/``a3br`` register them, ``a2lr``/
``a3lr`` unregister; ``br`` fires on the step after both are registered if both are still
there, and opens A1's door); A1 reaches G (``g``, team reward 1). A door opens one step
after its button event (door state is read from the flags before the step).

Isolated env of agent i: the teammates' events are a coin with probability ``sync_prob``
per step where the event is possible (A1: ``br`` after ``by``; A2: ``by`` at the start and
``br`` while registered on red; A3: ``bg`` at the start and ``br`` while on red).

Two labellings (see ``deeprm.envs.dynamics``). :class:`Team` / :class:`Isolated` are the
``"gated"`` one (the original code's): every event fires once, at its stage of the task
(``a2br`` only after green and before red, ...). :class:`PhysicalTeam` /
:class:`PhysicalIsolated` are the ``"physical"`` one (the seed paper's implementation):
``by``, ``bg``, ``a2br``/``a2lr``, ``a3br``/``a3lr`` and ``g`` fire on every arrival on (or
leave of) their cell at any stage, ``br`` once when A2 and A3 stayed on red together (in
isolation: a coin while the agent stays on red, after green); a button's flag (and door) is
set by its first event; done still needs the real progress (A1 on G with red pressed; A2,
A3: ``br``).
"""

from __future__ import annotations

import torch

from deeprm.envs.grid import (
    DEFAULT_SLIP,
    GridTensors,
    StepOut,
    apply_doors,
    label_bits,
    slip_actions,
)
from deeprm.envs.layout import DOOR_BLOCKS, GridMap
from deeprm.tasks import THREE_BUTTONS_LOCAL, THREE_BUTTONS_PROPS

_TEAM_FLAGS = ("yellow", "green", "red", "a2_on_red", "a3_on_red", "goal")
YELLOW, GREEN, RED, REG2, REG3, GOAL = range(6)


class _Base:
    def __init__(self, m: GridMap, slip: float, device: torch.device | str) -> None:
        if m.task != "three-buttons" or m.goal is None or set(m.buttons) != {
            "yellow",
            "green",
            "red",
        }:
            raise ValueError(f"map {m.name!r} is not a three-buttons map")
        self.map = m
        self.grid = GridTensors.build(m, device)
        self.slip = float(slip)
        self.device = torch.device(device)
        c = self.grid.cell
        self.yellow, self.green, self.red = (c(m.buttons[k]) for k in ("yellow", "green", "red"))
        self.goal = c(m.goal)
        door_of = {DOOR_BLOCKS[k]: k for k in m.doors}  # agent -> door colour
        self._door_tiles = torch.stack(
            [self.grid.cell_mask(m.doors.get(door_of.get(i, ""), frozenset())) for i in range(3)]
        )

    def _move(self, cells: torch.Tensor, actions: torch.Tensor, u_slip: torch.Tensor,
              door_open: torch.Tensor) -> torch.Tensor:
        cand = self.grid.move[cells, slip_actions(actions, u_slip, self.slip)]
        return apply_doors(cells, cand, self._door_tiles[self._movers], door_open)


class Team(_Base):
    """All three agents in one grid; label over ``THREE_BUTTONS_PROPS``."""

    propositions = THREE_BUTTONS_PROPS
    flag_names = _TEAM_FLAGS
    n_movers = 3
    labelling = "gated"

    def __init__(self, m: GridMap, slip: float = DEFAULT_SLIP, device: torch.device | str = "cpu"):
        super().__init__(m, slip, device)
        self._movers = torch.arange(3, device=self.device)
        self._starts = torch.tensor([self.grid.cell(s) for s in m.starts], device=self.device)

    def initial(self, batch: int) -> tuple[torch.Tensor, torch.Tensor]:
        cells = self._starts.expand(batch, 3).clone()
        return cells, torch.zeros(batch, len(_TEAM_FLAGS), dtype=torch.bool, device=self.device)

    def step(self, cells: torch.Tensor, flags: torch.Tensor, actions: torch.Tensor,
             u_slip: torch.Tensor, u_coin: torch.Tensor) -> StepOut:
        del u_coin  # no simulated teammates in the team env
        door_open = flags[:, [RED, YELLOW, GREEN]]  # A1 behind red, A2 yellow, A3 green
        return self.events(flags, self._move(cells, actions, u_slip, door_open))

    def special_cells(self, agent: int) -> tuple[int, ...]:
        """Cells whose occupancy by ``agent`` the events depend on (for compilation)."""
        return ((self.yellow, self.goal), (self.green, self.red), (self.red,))[agent]

    def events(self, flags: torch.Tensor, new: torch.Tensor) -> StepOut:
        """Label, next flags and team done, given the flags before the step and new cells."""
        y, gr, rd, reg2, reg3, gl = flags.unbind(-1)
        phase = gr & ~rd  # the red button stage
        a2_on, a3_on = new[:, 1] == self.red, new[:, 2] == self.red
        by = ~y & (new[:, 0] == self.yellow)
        bg = y & ~gr & (new[:, 1] == self.green)
        a2br, a2lr = phase & ~reg2 & a2_on, phase & reg2 & ~a2_on
        a3br, a3lr = phase & ~reg3 & a3_on, phase & reg3 & ~a3_on
        br = phase & reg2 & reg3 & a2_on & a3_on
        g = rd & ~gl & (new[:, 0] == self.goal)
        label = label_bits([by, bg, a2br, a2lr, a3br, a3lr, br, g])
        new_flags = torch.stack(
            [y | by, gr | bg, rd | br, (reg2 | a2br) & ~a2lr, (reg3 | a3br) & ~a3lr, gl | g], -1
        )
        return StepOut(new, new_flags, label, g)

    def door_flags(self) -> tuple[int | None, ...]:
        """Per agent, the index of the flag that opens its door (None: never blocked)."""
        return (RED, YELLOW, GREEN)


class Isolated(_Base):
    """Agent ``agent`` alone, teammates simulated; label over its local propositions."""

    n_movers = 1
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
        self.propositions = THREE_BUTTONS_LOCAL[agent]
        self.flag_names = (
            ("yellow", "red", "goal"),
            ("yellow", "green", "on_red", "red"),
            ("green", "on_red", "red"),
        )[agent]
        self._movers = torch.tensor([agent], device=self.device)
        self._start = self.grid.cell(m.starts[agent])

    def initial(self, batch: int) -> tuple[torch.Tensor, torch.Tensor]:
        cells = torch.full((batch, 1), self._start, dtype=torch.long, device=self.device)
        flags = torch.zeros(batch, len(self.flag_names), dtype=torch.bool, device=self.device)
        return cells, flags

    def step(self, cells: torch.Tensor, flags: torch.Tensor, actions: torch.Tensor,
             u_slip: torch.Tensor, u_coin: torch.Tensor) -> StepOut:
        coin = u_coin < self.sync_prob
        if self.agent == 0:  # A1: by, then simulated br, then g behind the red door
            y, rd, gl = flags.unbind(-1)
            new = self._move(cells, actions, u_slip, rd[:, None])
            by = ~y & (new[:, 0] == self.yellow)
            br = y & ~rd & coin
            g = rd & ~gl & (new[:, 0] == self.goal)
            return StepOut(new, torch.stack([y | by, rd | br, gl | g], -1),
                           label_bits([by, br, g]), g)
        if self.agent == 1:  # A2: simulated by, bg, a2br/a2lr, simulated br while on red
            y, gr, reg, rd = flags.unbind(-1)
            new = self._move(cells, actions, u_slip, y[:, None])
            on = new[:, 0] == self.red
            by = ~y & coin
            bg = y & ~gr & (new[:, 0] == self.green)
            phase = gr & ~rd
            a2br, a2lr = phase & ~reg & on, phase & reg & ~on
            br = phase & reg & on & coin
            new_flags = torch.stack([y | by, gr | bg, (reg | a2br) & ~a2lr, rd | br], -1)
            return StepOut(new, new_flags, label_bits([by, bg, a2br, a2lr, br]), br)
        gr, reg, rd = flags.unbind(-1)  # A3: simulated bg, a3br/a3lr, simulated br on red
        new = self._move(cells, actions, u_slip, gr[:, None])
        on = new[:, 0] == self.red
        bg = ~gr & coin
        phase = gr & ~rd
        a3br, a3lr = phase & ~reg & on, phase & reg & ~on
        br = phase & reg & on & coin
        new_flags = torch.stack([gr | bg, (reg | a3br) & ~a3lr, rd | br], -1)
        return StepOut(new, new_flags, label_bits([bg, a3br, a3lr, br]), br)


_PHYSICAL_TEAM_FLAGS = ("yellow", "green", "red", "a2_on_red", "a3_on_red", "a1_on_goal",
                        "a1_on_yellow", "a2_on_green")


class PhysicalTeam(Team):
    """:class:`Team` with physical labels: the button flags plus who stands on which cell."""

    flag_names = _PHYSICAL_TEAM_FLAGS
    labelling = "physical"

    def _occupancy(self, cells: torch.Tensor) -> torch.Tensor:
        """``[B, 5]``: A2 on red, A3 on red, A1 on G, A1 on yellow, A2 on green."""
        return torch.stack([cells[:, 1] == self.red, cells[:, 2] == self.red,
                            cells[:, 0] == self.goal, cells[:, 0] == self.yellow,
                            cells[:, 1] == self.green], -1)

    def initial(self, batch: int) -> tuple[torch.Tensor, torch.Tensor]:
        cells = self._starts.expand(batch, 3).clone()
        pressed = torch.zeros(batch, 3, dtype=torch.bool, device=self.device)
        return cells, torch.cat([pressed, self._occupancy(cells)], -1)

    def events(self, flags: torch.Tensor, new: torch.Tensor) -> StepOut:
        """Label, next flags and team done, given the flags before the step and new cells."""
        y, gr, rd, on2, on3, on_g, on_y, on_e = flags.unbind(-1)
        occ = self._occupancy(new)
        now2, now3, now_g, now_y, now_e = occ.unbind(-1)
        by, bg, g = ~on_y & now_y, ~on_e & now_e, ~on_g & now_g
        a2br, a2lr = ~on2 & now2, on2 & ~now2
        a3br, a3lr = ~on3 & now3, on3 & ~now3
        br = ~rd & on2 & on3 & now2 & now3
        label = label_bits([by, bg, a2br, a2lr, a3br, a3lr, br, g])
        new_flags = torch.cat([torch.stack([y | by, gr | bg, rd | br], -1), occ], -1)
        return StepOut(new, new_flags, label, g & rd)


class PhysicalIsolated(Isolated):
    """:class:`Isolated` with physical labels (flags: progress, then occupancy)."""

    labelling = "physical"

    def __init__(
        self,
        m: GridMap,
        agent: int,
        slip: float = DEFAULT_SLIP,
        sync_prob: float = 0.3,
        device: torch.device | str = "cpu",
    ):
        super().__init__(m, agent, slip, sync_prob, device)
        self.flag_names = (
            ("yellow", "red", "on_goal", "on_yellow"),
            ("yellow", "green", "on_red", "red", "on_green"),
            ("green", "on_red", "red"),
        )[agent]
        # occupancy flags: column -> the cell it watches
        self._watch = ({2: self.goal, 3: self.yellow}, {2: self.red, 4: self.green},
                       {1: self.red})[agent]

    def initial(self, batch: int) -> tuple[torch.Tensor, torch.Tensor]:
        cells, flags = super().initial(batch)
        for col, cell in self._watch.items():
            flags[:, col] = cells[:, 0] == cell
        return cells, flags

    def step(self, cells: torch.Tensor, flags: torch.Tensor, actions: torch.Tensor,
             u_slip: torch.Tensor, u_coin: torch.Tensor) -> StepOut:
        coin = u_coin < self.sync_prob
        if self.agent == 0:  # A1: by on yellow, simulated br after yellow, g on G
            y, rd, on_g, on_y = flags.unbind(-1)
            new = self._move(cells, actions, u_slip, rd[:, None])
            now_g, now_y = new[:, 0] == self.goal, new[:, 0] == self.yellow
            by, g = ~on_y & now_y, ~on_g & now_g
            br = y & ~rd & coin
            return StepOut(new, torch.stack([y | by, rd | br, now_g, now_y], -1),
                           label_bits([by, br, g]), g & rd)
        if self.agent == 1:  # A2: simulated by, bg, a2br/a2lr, simulated br staying on red
            y, gr, on_r, rd, on_e = flags.unbind(-1)
            new = self._move(cells, actions, u_slip, y[:, None])
            now_r, now_e = new[:, 0] == self.red, new[:, 0] == self.green
            by, bg = ~y & coin, ~on_e & now_e
            a2br, a2lr = ~on_r & now_r, on_r & ~now_r
            br = gr & ~rd & on_r & now_r & coin
            new_flags = torch.stack([y | by, gr | bg, now_r, rd | br, now_e], -1)
            return StepOut(new, new_flags, label_bits([by, bg, a2br, a2lr, br]), br)
        gr, on_r, rd = flags.unbind(-1)  # A3: simulated bg, a3br/a3lr, simulated br on red
        new = self._move(cells, actions, u_slip, gr[:, None])
        now_r = new[:, 0] == self.red
        bg = ~gr & coin
        a3br, a3lr = ~on_r & now_r, on_r & ~now_r
        br = gr & ~rd & on_r & now_r & coin
        return StepOut(new, torch.stack([gr | bg, now_r, rd | br], -1),
                       label_bits([bg, a3br, a3lr, br]), br)
