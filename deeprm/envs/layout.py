"""GridMap: the static layout of a cooperative grid task (pure data, no tensors).

Cells are ``(row, col)``, 0-indexed, row 0 at the top (up = row - 1), col 0 at the left.
Agents are 0-indexed here (agent 0 is the paper's A1).

* ``three-buttons``: 3 agents; ``buttons`` maps ``yellow``/``green``/``red`` to the button
  cell, ``doors`` maps the same colours to the door's tiles, ``goal`` is A1's goal G.
  A closed door blocks one agent only (``DOOR_BLOCKS``).
* ``rendezvous``: N agents; ``rendezvous`` is the meeting cell W; ``goals[i]`` is agent
  i's own goal.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass, field

Cell = tuple[int, int]

DOOR_COLOURS: tuple[str, ...] = ("yellow", "green", "red")
# Which agent (0-indexed) each closed door blocks: yellow blocks A2, green A3, red A1.
DOOR_BLOCKS: dict[str, int] = {"yellow": 1, "green": 2, "red": 0}


@dataclass(frozen=True)
class GridMap:
    name: str
    task: str  # "three-buttons" | "rendezvous"
    height: int
    width: int
    walls: frozenset[Cell]
    starts: tuple[Cell, ...]  # per agent
    # three-buttons
    buttons: dict[str, Cell] = field(default_factory=dict)
    doors: dict[str, frozenset[Cell]] = field(default_factory=dict)
    goal: Cell | None = None
    # rendezvous
    rendezvous: Cell | None = None
    goals: tuple[Cell, ...] = ()

    @property
    def n_agents(self) -> int:
        return len(self.starts)

    def __hash__(self) -> int:  # dict fields are not hashable; a map is identified by content
        return hash((self.name, self.task, self.height, self.width, self.walls, self.starts))

    def in_bounds(self, cell: Cell) -> bool:
        r, c = cell
        return 0 <= r < self.height and 0 <= c < self.width


STEPS = ((-1, 0), (0, 1), (1, 0), (0, -1))  # the four moves between neighbouring cells


def reachable(m: GridMap, source: Cell, blocked: Iterable[Cell] = ()) -> set[Cell]:
    """Cells reachable from ``source`` by 4-neighbour moves avoiding walls and ``blocked``."""
    avoid = m.walls | frozenset(blocked)
    seen, todo = {source}, deque([source])
    while todo:
        r, c = todo.popleft()
        for dr, dc in STEPS:
            nxt = (r + dr, c + dc)
            if nxt not in seen and m.in_bounds(nxt) and nxt not in avoid:
                seen.add(nxt)
                todo.append(nxt)
    return seen
