"""The ``.map`` text format: :func:`parse_map`, :func:`load_map` and :func:`format_map`.

A map file is a grid plus ``key: value`` lines (before or after the grid), e.g.::

    # ThreeButtons (Neary et al. 2021)
    task: three-buttons
    1 . Y # . 2 . # 3 .
    . . . # . . . # . .
    . . . # y y y # e e
    ...

Grid rows are single-character cells separated by single spaces, row 0 first; all rows have
the same number of cells and the grid is one contiguous block of lines (2x2 to 64x64).
Cells: ``.`` floor, ``#`` wall, ``1``-``9`` start of agent A_k (agent index k-1), ``Y`` / ``E``
/ ``R`` the yellow / green / red button, ``y`` / ``e`` / ``r`` a tile of the yellow / green /
red door, ``G`` the goal (three-buttons: A1's goal), ``W`` the rendezvous cell. A start
written in the grid sits on a floor cell.

A line is a grid row whenever it is made only of single characters separated by single spaces
(so ``# . . #`` is a row starting with a wall). Any other line whose first non-blank character
is ``#`` is a comment; a lone ``#`` is a comment too. Other lines are ``key: value`` (a
trailing ``# comment`` is allowed):

* ``task: three-buttons`` or ``task: rendezvous`` (required);
* ``name: NAME`` (optional; overrides the ``name`` argument of :func:`parse_map`);
* ``start K: ROW,COL`` start of agent K (1-indexed), on any non-wall cell; needed for agents
  10 and above and for a start that shares its cell with something else;
* ``goal K: ROW,COL`` rendezvous only: agent K's own goal (always given this way, since goals
  may coincide with other agents' starts).

Agents are numbered 1..N without gaps. three-buttons needs exactly 3 agents, one ``G`` and,
for each colour, one button and at least one door tile; rendezvous needs one ``W``, a goal
line per agent and no buttons, doors or ``G``. The team must be able to finish the task:
a goal, button or rendezvous cell that the agent who needs it cannot reach is an error
(``deeprm.envs.oracle.unreachable``). Every problem raises one :class:`MapError` naming
the source, the 1-based line and column in the file (where one applies) and the problem.
"""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

from deeprm.envs.layout import DOOR_COLOURS, Cell, GridMap
from deeprm.rm.errors import read_text, text_lines, undecodable
from deeprm.tasks import MAX_RENDEZVOUS_AGENTS, TASKS

MIN_SIZE, MAX_SIZE = 2, 64
BUTTON_CHARS: dict[str, str] = {"yellow": "Y", "green": "E", "red": "R"}
DOOR_CHARS: dict[str, str] = {"yellow": "y", "green": "e", "red": "r"}
ALLOWED = ". # 1-9 Y E R y e r G W"
_CELL_CHARS = set(".#123456789YERyerGW")
_THREE_BUTTONS_ONLY = set("YERyerG")

_ROW = re.compile(r"\S( \S)*")
_KEY = re.compile(r"(?P<key>[A-Za-z]+)(?:\s+(?P<num>[0-9]+))?\s*:\s*(?P<value>[^#]*?)\s*(?:#.*)?")
_COORD = re.compile(r"([0-9]+)\s*,\s*([0-9]+)")  # ASCII digits (\d takes any script's)
_BIG = 10**9  # what a number of more digits reads as (int() refuses past 4300 digits)

Where = tuple[int, int]  # (line, column) in the file, both 1-based
Found = dict[str, list[tuple[Cell, Where]]]  # grid character -> its cells, in reading order


class MapError(ValueError):
    """A map that cannot be parsed or is not a valid task map.

    ``str(err)`` reads ``SOURCE:LINE:COL: PROBLEM`` (line and column where they apply).
    """

    def __init__(
        self, problem: str, source: str, line: int | None = None, col: int | None = None
    ) -> None:
        self.problem, self.source, self.line, self.col = problem, source, line, col
        where = source + (f":{line}" if line else "") + (f":{col}" if line and col else "")
        super().__init__(f"{where}: {problem}")


class _Parser:
    """One parse of one text; ``fail`` raises with this text's source."""

    def __init__(self, source: str) -> None:
        self.source = source
        self.rows: list[list[str]] = []
        self.row_at: list[Where] = []  # (line, column of the first cell) per grid row
        self.keys: dict[str, tuple[str, Where]] = {}
        self.lines: dict[str, dict[int, tuple[Cell, Where]]] = {"start": {}, "goal": {}}
        self.start_at: dict[int, tuple[Cell, Where]] = {}

    def fail(self, problem: str, at: Where | None = None) -> MapError:
        line, col = at if at else (None, None)
        return MapError(problem, self.source, line, col)

    def cell_at(self, r: int, c: int) -> Where:
        line, col = self.row_at[r]
        return line, col + 2 * c

    def read(self, text: str) -> None:
        grid_state = "before"  # -> "in" -> "after"
        for n, raw in enumerate(text_lines(text), start=1):
            body = raw.strip()
            indent = len(raw) - len(raw.lstrip())
            if body and body != "#" and _ROW.fullmatch(body):
                if grid_state == "after":
                    raise self.fail("grid rows must be one contiguous block of lines", (n, 1))
                grid_state = "in"
                self.read_row(body, (n, indent + 1))
                continue
            if grid_state == "in":
                grid_state = "after"
            if body and not body.startswith("#"):
                self.read_key(body, (n, indent + 1))

    def read_row(self, body: str, at: Where) -> None:
        cells = body.split(" ")
        for c, ch in enumerate(cells):
            if ch not in _CELL_CHARS:
                problem = f"unknown character {ch!r}; allowed: {ALLOWED}"
                raise self.fail(problem, (at[0], at[1] + 2 * c))
        if self.rows and len(cells) != len(self.rows[0]):
            raise self.fail(
                f"row {len(self.rows)} has {len(cells)} cells, expected {len(self.rows[0])}", at
            )
        self.rows.append(cells)
        self.row_at.append(at)

    def read_key(self, body: str, at: Where) -> None:
        m = _KEY.fullmatch(body)
        if not m:
            raise self.fail(
                f"bad line {body!r}: expected a grid row, a '# comment' or a 'key: value' line", at
            )
        key, num, value = m["key"], m["num"], m["value"]
        if key in ("task", "name"):
            if num is not None or not value:
                raise self.fail(f"bad '{key}:' line; expected '{key}: VALUE'", at)
            if key in self.keys:
                raise self.fail(f"second '{key}:' line (first on line {self.keys[key][1][0]})", at)
            if key == "task" and value not in TASKS:
                raise self.fail(f"unknown task {value!r}; expected one of {', '.join(TASKS)}", at)
            self.keys[key] = (value, at)
        elif key in ("start", "goal"):
            coord = _COORD.fullmatch(value)
            if num is None or _number(num) < 1 or not coord:
                raise self.fail(f"bad '{key}' line; expected '{key} K: ROW,COL' with K >= 1", at)
            k = _number(num)
            if k in self.lines[key]:
                first = self.lines[key][k][1][0]
                raise self.fail(f"second '{key} {k}:' line (first on line {first})", at)
            self.lines[key][k] = ((_number(coord[1]), _number(coord[2])), at)
        else:
            raise self.fail(f"unknown key {key!r}; expected task, name, start K or goal K", at)

    def place(self, what: str, cell: Cell, at: Where, walls: frozenset[Cell]) -> None:
        """Check a cell given by a ``start``/``goal`` line: in bounds and not a wall."""
        r, c = cell
        if not (0 <= r < len(self.rows) and 0 <= c < len(self.rows[0])):
            h, w = len(self.rows), len(self.rows[0])
            raise self.fail(f"{what} at {cell} is outside the {h}x{w} grid", at)
        if cell in walls:
            raise self.fail(f"{what} at {cell} is on a wall", at)

    def build(self, name: str) -> GridMap:
        if "task" not in self.keys:
            raise self.fail("missing 'task:' line (task: three-buttons or task: rendezvous)")
        task = self.keys["task"][0]
        name = self.keys.get("name", (name, None))[0]
        if not self.rows:
            raise self.fail("no grid rows")
        h, w = len(self.rows), len(self.rows[0])
        if not (MIN_SIZE <= h <= MAX_SIZE and MIN_SIZE <= w <= MAX_SIZE):
            raise self.fail(
                f"map is {h}x{w}; sizes from {MIN_SIZE}x{MIN_SIZE} to {MAX_SIZE}x{MAX_SIZE}",
                self.row_at[0],
            )
        found: Found = {}
        for r, row in enumerate(self.rows):
            for c, ch in enumerate(row):
                if ch != ".":
                    found.setdefault(ch, []).append(((r, c), self.cell_at(r, c)))
        if task == "rendezvous":
            wrong = [found[ch][0] for ch in _THREE_BUTTONS_ONLY & found.keys()]
            if wrong:
                cell, where = min(wrong, key=lambda cw: cw[1])
                ch = self.rows[cell[0]][cell[1]]
                raise self.fail(f"{ch!r} is a three-buttons cell; not allowed in rendezvous", where)
        elif "W" in found:
            where = found["W"][0][1]
            raise self.fail("'W' is a rendezvous cell; not allowed in three-buttons", where)
        walls = frozenset(cell for cell, _ in found.get("#", []))
        base = GridMap(name, task, h, w, walls, self.starts(found, walls))
        if task == "three-buttons":
            return self.three_buttons(base, found)
        return self.rendezvous(base, found)

    def check_reachable(self, m: GridMap) -> None:
        """A MapError at the cell that the agent who needs it cannot reach, if any."""
        from deeprm.envs.oracle import unreachable

        why = unreachable(m)
        if why is None:
            return
        problem, cell = why
        goal_lines = {c: at for c, at in self.lines["goal"].values()}
        at = goal_lines.get(cell) if m.task == "rendezvous" and cell != m.rendezvous else None
        raise self.fail(f"not solvable: {problem}", at or self.cell_at(*cell))

    def starts(self, found: Found, walls: frozenset[Cell]) -> tuple[Cell, ...]:
        at: dict[int, tuple[Cell, Where]] = {}
        for k in range(1, 10):
            for cell, where in found.get(str(k), []):
                if k in at:
                    raise self.fail(f"duplicate start for agent {k} (also at {at[k][0]})", where)
                at[k] = (cell, where)
        for k, (cell, where) in sorted(self.lines["start"].items()):
            if k in at:
                raise self.fail(f"duplicate start for agent {k} (also at {at[k][0]})", where)
            self.place(f"start of agent {k}", cell, where, walls)
            at[k] = (cell, where)
        if not at:
            raise self.fail("no agent starts (digits 1-9 in the grid or 'start K:' lines)")
        for k in range(1, max(at) + 1):
            if k not in at:
                raise self.fail(
                    f"missing start for agent {k}; agents must be numbered 1..N without gaps"
                )
        self.start_at = at
        return tuple(at[k][0] for k in sorted(at))

    def three_buttons(self, base: GridMap, found: Found) -> GridMap:
        if base.n_agents != 3:
            extra = self.start_at[4][1] if base.n_agents > 3 else None
            raise self.fail(f"three-buttons needs exactly 3 agents, got {base.n_agents}", extra)
        if self.lines["goal"]:
            _, (_, where) = min(self.lines["goal"].items())
            problem = "'goal K:' lines are for rendezvous; three-buttons uses a 'G' cell"
            raise self.fail(problem, where)
        buttons: dict[str, Cell] = {}
        doors: dict[str, frozenset[Cell]] = {}
        for colour in DOOR_COLOURS:
            b, d = BUTTON_CHARS[colour], DOOR_CHARS[colour]
            if len(found.get(b, [])) > 1:
                first, (_, where) = found[b][0][0], found[b][1]
                raise self.fail(f"second {colour} button {b!r} (first at {first})", where)
            if b in found and d not in found:
                raise self.fail(f"{colour} button {b!r} has no door tiles {d!r}", found[b][0][1])
            if d in found and b not in found:
                raise self.fail(f"{colour} door {d!r} has no button {b!r}", found[d][0][1])
            if b not in found:
                raise self.fail(f"three-buttons needs a {colour} button {b!r} and door {d!r}")
            buttons[colour] = found[b][0][0]
            doors[colour] = frozenset(cell for cell, _ in found[d])
        goal = found.get("G", [])
        if not goal:
            raise self.fail("missing goal: three-buttons needs a 'G' cell")
        if len(goal) > 1:
            raise self.fail(f"second goal 'G' (first at {goal[0][0]})", goal[1][1])
        return dataclasses.replace(base, buttons=buttons, doors=doors, goal=goal[0][0])

    def rendezvous(self, base: GridMap, found: Found) -> GridMap:
        n = base.n_agents
        if n > MAX_RENDEZVOUS_AGENTS:
            problem = f"rendezvous has at most {MAX_RENDEZVOUS_AGENTS} agents, got {n}"
            raise self.fail(problem, self.start_at[MAX_RENDEZVOUS_AGENTS + 1][1])
        meet = found.get("W", [])
        if not meet:
            raise self.fail("rendezvous needs a rendezvous cell 'W'")
        if len(meet) > 1:
            raise self.fail(f"two rendezvous cells 'W' (first at {meet[0][0]})", meet[1][1])
        goals = self.lines["goal"]
        for k, (cell, where) in sorted(goals.items()):
            if k > n:
                raise self.fail(f"goal for agent {k}, but the map has {n} agents", where)
            self.place(f"goal of agent {k}", cell, where, base.walls)
        for k in range(1, n + 1):
            if k not in goals:
                raise self.fail(f"missing goal for agent {k}: add a 'goal {k}: ROW,COL' line")
        ordered = tuple(goals[k][0] for k in range(1, n + 1))
        return dataclasses.replace(base, rendezvous=meet[0][0], goals=ordered)


def _number(digits: str) -> int:
    """An agent number or coordinate; one of more than 9 digits is out of range anyway."""
    return int(digits) if len(digits) <= 9 else _BIG


def parse_map(text: str, name: str = "<string>", source: str | None = None) -> GridMap:
    """Parse map text (see the module docstring); ``source`` names the text in errors."""
    parser = _Parser(source if source is not None else name)
    parser.read(text)
    m = parser.build(name)
    parser.check_reachable(m)
    return m


def load_map(path: str | Path) -> GridMap:
    """Read a ``.map`` file; its name is the ``name:`` line, else the file's stem."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as e:
        raise MapError(f"cannot read map file: {e.strerror or e}", str(path)) from None
    try:
        text = read_text(data)
    except UnicodeDecodeError as e:
        line, col, byte = undecodable(data, e)
        raise MapError(f"not UTF-8 text ({byte})", str(path), line, col) from None
    return parse_map(text, name=path.stem, source=str(path))


def feature_grid(m: GridMap) -> list[list[str]]:
    """``m``'s cells as format characters (walls, doors, buttons, G, W), without the starts."""
    grid = [["#" if (r, c) in m.walls else "." for c in range(m.width)] for r in range(m.height)]
    for colour, tiles in m.doors.items():
        for r, c in tiles:
            grid[r][c] = DOOR_CHARS[colour]
    for colour, (r, c) in m.buttons.items():
        grid[r][c] = BUTTON_CHARS[colour]
    for cell, ch in ((m.goal, "G"), (m.rendezvous, "W")):
        if cell is not None:
            grid[cell[0]][cell[1]] = ch
    return grid


def format_map(m: GridMap) -> str:
    """The text of ``m`` in the map format; ``parse_map(format_map(m)) == m``."""
    if "#" in m.name or "\n" in m.name or not m.name.strip() or m.name != m.name.strip():
        raise ValueError(f"map name {m.name!r} cannot be written in the map format")
    grid = feature_grid(m)
    extra = []
    for i, (r, c) in enumerate(m.starts):
        if i < 9 and grid[r][c] == ".":
            grid[r][c] = str(i + 1)
        else:
            extra.append(f"start {i + 1}: {r},{c}")
    extra += [f"goal {i + 1}: {r},{c}" for i, (r, c) in enumerate(m.goals)]
    lines = [f"name: {m.name}", f"task: {m.task}", *(" ".join(row) for row in grid), *extra]
    return "\n".join(lines) + "\n"
