"""Plain-text pictures of a :class:`GridMap`, for logs, debugging and the terminal.

:func:`draw_map` uses the characters of the map format (``deeprm.envs.mapfile``): ``.`` floor,
``#`` wall, ``Y`` / ``E`` / ``R`` buttons, ``y`` / ``e`` / ``r`` closed door tiles, ``G`` the
goal, ``W`` the rendezvous cell; the tiles of an open door are drawn as ``_``. Agents are
overlaid on top: agent A_k as the digit ``k`` (1-9), agents A10 and above as ``@``, and a cell
holding several agents as ``*``. Column indices run along the top (tens digits on a line of
their own above the units once the map is wider than 10) and row indices down the left. For
rendezvous a legend follows, ``A1 (0,0)->(9,7)`` per agent (start -> own goal); when
``positions`` are given a line ``at: A1 (r,c) ...`` lists them too.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

from deeprm.envs.layout import DOOR_COLOURS, Cell, GridMap
from deeprm.envs.mapfile import feature_grid

OPEN_DOOR = "_"
MANY_AGENTS = "*"
HIGH_AGENT = "@"  # agents A10 and above
LEGEND_WIDTH = 100


def _cell(cell: Cell) -> str:
    return f"({cell[0]},{cell[1]})"


def _legend(prefix: str, entries: Iterable[str]) -> list[str]:
    """``prefix`` then ``entries`` separated by two spaces, wrapped at ``LEGEND_WIDTH``."""
    indent = len(prefix) + 2 if prefix else 0
    lines, line = [], prefix
    for entry in entries:
        if line.strip() and len(line) + 2 + len(entry) > LEGEND_WIDTH:
            lines.append(line)
            line = " " * indent
        line += ("  " if line.strip() else "") + entry
    return [*lines, line]


def draw_map(
    m: GridMap, positions: Sequence[Cell] | None = None, open_doors: set[str] | None = None
) -> str:
    """The map as text (see the module doc), agents drawn at ``positions`` (default: starts).

    ``open_doors`` names the colours of the doors to draw open.
    """
    open_doors = set(open_doors or ())
    if not open_doors <= set(DOOR_COLOURS):
        raise ValueError(f"unknown door colours {sorted(open_doors - set(DOOR_COLOURS))}")
    agents = list(m.starts if positions is None else positions)
    if len(agents) != m.n_agents:
        raise ValueError(f"{len(agents)} positions for {m.n_agents} agents")
    for cell in agents:
        if not m.in_bounds(cell):
            raise ValueError(f"position {cell} is outside the {m.height}x{m.width} map")
    grid = feature_grid(m)
    for colour in open_doors & m.doors.keys():
        for r, c in m.doors[colour]:
            grid[r][c] = OPEN_DOOR
    here: dict[Cell, list[int]] = {}
    for i, cell in enumerate(agents):
        here.setdefault(cell, []).append(i)
    for (r, c), ids in here.items():
        if len(ids) > 1:
            grid[r][c] = MANY_AGENTS
        else:
            grid[r][c] = str(ids[0] + 1) if ids[0] < 9 else HIGH_AGENT
    pad = " " * (len(str(m.height - 1)) + 1)
    lines = []
    if m.width > 10:
        lines.append(pad + " ".join(str(c // 10) if c >= 10 else " " for c in range(m.width)))
    lines.append(pad + " ".join(str(c % 10) for c in range(m.width)))
    lines += [f"{r:>{len(pad) - 1}} " + " ".join(row) for r, row in enumerate(grid)]
    if m.task == "rendezvous":
        pairs = enumerate(zip(m.starts, m.goals, strict=False))
        entries = (f"A{i + 1} {_cell(s)}->{_cell(g)}" for i, (s, g) in pairs)
        lines += _legend(f"W {_cell(m.rendezvous)}:" if m.rendezvous else "", entries)
    if positions is not None:
        lines += _legend("at:", (f"A{i + 1} {_cell(cell)}" for i, cell in enumerate(agents)))
    return "\n".join(line.rstrip() for line in lines) + "\n"
