"""Seeded map generators for both tasks, and the solvability check every map must pass.

* :func:`three_buttons_map` keeps the original topology, scaled to ``size`` x ``size``: a left
  room for A1 with the yellow button; a middle room whose top holds A2's start, cut off by
  the yellow door (1-3 rows thick, the room's full width), below which is the green button;
  a right room whose top holds A3's start, cut off by the green door, below which is the red
  button, reached from the lower middle room through a gap in the wall between them; and a
  bottom corridor, open to A1's room only, where the red door (1-3 columns thick, the
  corridor's full height) guards the goal G. Room widths, door rows, thicknesses and the
  cells of the starts, buttons and goal vary a little with the seed.
* :func:`rendezvous_map`: an open ``size`` x ``size`` grid with W near the centre, starts and
  goals spread out (best-candidate sampling) and all distinct, and optional seeded walls at
  density ``walls`` that never disconnect the free cells.

Both are deterministic given their arguments. Generated maps have names that
``deeprm.envs.named.get_map`` turns back into the same map (``seed`` 0 and ``walls`` 0 are
left out of the name):

* ``three-buttons-<size>[-s<seed>]``, e.g. ``three-buttons-25``;
* ``rendezvous-<size>x<agents>[-s<seed>][-w<percent of walls>]``, e.g. ``rendezvous-25x4``.
"""

from __future__ import annotations

import random
import re
from collections.abc import Iterable

from deeprm.envs.layout import DOOR_BLOCKS, DOOR_COLOURS, Cell, GridMap, reachable
from deeprm.envs.mapfile import MapError
from deeprm.tasks import MAX_RENDEZVOUS_AGENTS

MIN_GEN_SIZE, MAX_GEN_SIZE = 7, 50
MAX_WALL_DENSITY = 0.4
_THREE_BUTTONS_NAME = re.compile(r"three-buttons-(\d+)(?:-s(\d+))?")
_RENDEZVOUS_NAME = re.compile(r"rendezvous-(\d+)x(\d+)(?:-s(\d+))?(?:-w(\d+))?")


def check_solvable(m: GridMap) -> None:
    """Raise :class:`MapError` with the reason unless the team can complete ``m``'s task.

    ThreeButtons, in task order, each agent seeing only the door that blocks it: A1 start ->
    yellow (red closed); A2 start -> green (yellow open); A2 green -> red and A3 start -> red
    (green open); A1 yellow -> G (red open). Rendezvous: every agent reaches W, then its goal.
    Also checked: features in bounds, off walls, and distinct where the task needs it.
    """

    def need(ok: bool, reason: str) -> None:
        if not ok:
            raise MapError(f"not solvable: {reason}", m.name)

    named = {f"start of A{i + 1}": s for i, s in enumerate(m.starts)}
    tiles: list[Cell] = []
    if m.task == "three-buttons":
        need(m.n_agents == 3, f"three-buttons needs 3 agents, got {m.n_agents}")
        need(set(m.buttons) == set(DOOR_COLOURS), "three-buttons needs a button of each colour")
        need(set(m.doors) == set(DOOR_COLOURS) and all(m.doors.values()), "missing door tiles")
        need(m.goal is not None, "no goal G")
        named |= {f"{colour} button": m.buttons[colour] for colour in DOOR_COLOURS}
        named["goal G"] = m.goal
        tiles = [t for colour in DOOR_COLOURS for t in m.doors[colour]]
        need(len(set(tiles)) == len(tiles), "door tiles of two colours overlap")
        need(all(m.in_bounds(t) and t not in m.walls for t in tiles), "door tile off-grid or wall")
    elif m.task == "rendezvous":
        n = m.n_agents
        need(1 <= n <= MAX_RENDEZVOUS_AGENTS, f"needs 1..{MAX_RENDEZVOUS_AGENTS} agents, got {n}")
        need(m.rendezvous is not None and len(m.goals) == n, "needs W and one goal per agent")
        need(not (m.buttons or m.doors or m.goal), "rendezvous has no buttons, doors or G")
        named["W"] = m.rendezvous
    else:
        raise MapError(f"not solvable: unknown task {m.task!r}", m.name)
    for what, cell in named.items():
        need(m.in_bounds(cell) and cell not in m.walls, f"{what} {cell} off the grid or on a wall")
        need(cell not in tiles, f"{what} {cell} on a door tile")
    cells = list(named.values())
    need(len(set(cells)) == len(cells), "starts, buttons, goal and W must be distinct cells")
    if m.task == "rendezvous":
        goals = {f"goal of A{i + 1}": g for i, g in enumerate(m.goals)}
        for what, cell in goals.items():
            need(m.in_bounds(cell) and cell not in m.walls, f"{what} {cell} off-grid or on a wall")
        need(len(set(m.goals)) == n and m.rendezvous not in m.goals, "goals must be distinct")
        around = reachable(m, m.rendezvous)
        for what, cell in (named | goals).items():
            need(cell in around, f"{what} {cell} and W {m.rendezvous} are not connected")
        return

    def path(agent: int, src: str, dst: str, shut: Iterable[str]) -> None:
        mine = [colour for colour in shut if DOOR_BLOCKS[colour] == agent]
        ok = named[dst] in reachable(m, named[src], [t for c in mine for t in m.doors[c]])
        doors = f"{mine[0]} door closed" if mine else "its door open"
        need(ok, f"A{agent + 1} cannot reach the {dst} {named[dst]} from the {src} "
             f"{named[src]} ({doors})")

    path(0, "start of A1", "yellow button", ["yellow", "green", "red"])
    path(1, "start of A2", "green button", ["green", "red"])
    path(1, "green button", "red button", ["red"])
    path(2, "start of A3", "red button", ["red"])
    path(0, "yellow button", "goal G", [])


def _check_args(size: int, seed: int) -> None:
    if not MIN_GEN_SIZE <= size <= MAX_GEN_SIZE:
        sizes = f"{MIN_GEN_SIZE}..{MAX_GEN_SIZE}"
        raise ValueError(f"generated maps are {sizes} cells wide, got {size}")
    if seed < 0:
        raise ValueError(f"seeds are non-negative, got {seed}")


def _clamp(x: int, lo: int, hi: int) -> int:
    return max(lo, min(hi, x))


def _place(
    rng: random.Random, rows: range, cols: range, anchor: tuple[float, float], used: set[Cell]
) -> Cell:
    """A free cell of the room ``rows`` x ``cols`` near its relative ``anchor``, jittered."""
    jr, jc = max(1, len(rows) // 4), max(1, len(cols) // 4)
    r = rows[0] + round(anchor[0] * (len(rows) - 1)) + rng.randint(-jr, jr)
    c = cols[0] + round(anchor[1] * (len(cols) - 1)) + rng.randint(-jc, jc)
    free = [(i, j) for i in rows for j in cols if (i, j) not in used]
    cell = min(free, key=lambda x: abs(x[0] - r) + abs(x[1] - c))
    used.add(cell)
    return cell


def three_buttons_map(size: int, seed: int = 0) -> GridMap:
    """A solvable ``size`` x ``size`` ThreeButtons map (7 <= size <= 50), see module doc."""
    _check_args(size, seed)
    rng = random.Random(f"three-buttons/{size}/{seed}")
    inner = size - 2  # columns left for the three rooms
    wl = _clamp(round(inner * 3 / 8) + rng.randint(-1, 1), 1, inner - 2)
    wm = _clamp(round(inner * 3 / 8) + rng.randint(-1, 1), 1, inner - wl - 1)
    x1, x2 = wl, wl + 1 + wm  # wall columns: left|middle and middle|right
    band = _clamp(round(size / 5) + rng.randint(-1, 1), 1, size - 4)  # bottom corridor rows
    top = size - 1 - band  # rows 0..top-1 are the rooms; row `top` is a wall right of x1

    def door_rows() -> range:
        thick = min(rng.randint(1, 3), top - 2)
        first = _clamp(round(top * 2 / 7) + rng.randint(-1, 1), 1, top - 1 - thick)
        return range(first, first + thick)

    yellow_rows, green_rows = door_rows(), door_rows()
    gap = rng.randint(max(yellow_rows[-1], green_rows[-1]) + 1, top - 1)  # x2 open from here
    walls = {(r, x1) for r in range(top + 1)} | {(top, c) for c in range(x1, size)}
    walls |= {(r, x2) for r in range(gap)}
    goal_w = max(1, round(size / 10))
    thick = _clamp(rng.randint(1, 3), 1, size - goal_w - x1 - 1)
    red_cols = range(size - goal_w - thick, size - goal_w)
    mid, right, bottom = range(x1 + 1, x2), range(x2 + 1, size), range(top + 1, size)
    doors = {
        "yellow": frozenset((r, c) for r in yellow_rows for c in mid),
        "green": frozenset((r, c) for r in green_rows for c in right),
        "red": frozenset((r, c) for r in bottom for c in red_cols),
    }
    used: set[Cell] = set()
    starts = (
        _place(rng, range(top), range(x1), (0, 0), used),
        _place(rng, range(yellow_rows[0]), mid, (0, 0.5), used),
        _place(rng, range(green_rows[0]), right, (0, 0), used),
    )
    buttons = {
        "yellow": _place(rng, range(top), range(x1), (0, 1), used),
        "green": _place(rng, range(yellow_rows[-1] + 1, top), mid, (0.5, 1), used),
        "red": _place(rng, range(green_rows[-1] + 1, top), right, (1, 1), used),
    }
    goal = _place(rng, bottom, range(red_cols[-1] + 1, size), (0, 1), used)
    m = GridMap(
        generated_name("three-buttons", size, seed=seed), "three-buttons", size, size,
        frozenset(walls), starts, buttons=buttons, doors=doors, goal=goal,
    )
    check_solvable(m)
    return m


def _spread(rng: random.Random, free: list[Cell], chosen: list[Cell], k: int = 12) -> Cell:
    """Best-candidate sampling: of ``k`` random free cells, the farthest from ``chosen``."""
    taken = set(chosen)
    options = [cell for cell in free if cell not in taken]
    best = max(
        (rng.choice(options) for _ in range(k)),
        key=lambda x: min(abs(x[0] - y[0]) + abs(x[1] - y[1]) for y in chosen),
    )
    chosen.append(best)
    return best


def _splits(free: set[Cell], cell: Cell) -> bool:
    """Whether walling ``cell`` could disconnect ``free``: its free neighbours are not joined
    around it within its 3x3 neighbourhood (a cheap sufficient test for "it does not")."""
    r, c = cell
    ring = [(r - 1, c), (r - 1, c + 1), (r, c + 1), (r + 1, c + 1),
            (r + 1, c), (r + 1, c - 1), (r, c - 1), (r - 1, c - 1)]
    on = [x in free for x in ring]
    runs = sum(1 for i in range(0, 8, 2) if on[i] and not (on[i - 1] and on[i - 2]))
    return runs > 1


def rendezvous_map(size: int, n_agents: int, seed: int = 0, walls: float = 0.0) -> GridMap:
    """A solvable ``size`` x ``size`` Rendezvous map for ``n_agents`` (1..20), see module doc.

    ``walls`` is the wall density (0 to 0.4, rounded to a whole percent).
    """
    _check_args(size, seed)
    if not 1 <= n_agents <= MAX_RENDEZVOUS_AGENTS:
        raise ValueError(f"rendezvous has 1..{MAX_RENDEZVOUS_AGENTS} agents, got {n_agents}")
    if not 0 <= walls <= MAX_WALL_DENSITY:
        raise ValueError(f"wall density must be in [0, {MAX_WALL_DENSITY}], got {walls}")
    percent = round(walls * 100)
    rng = random.Random(f"rendezvous/{size}/{n_agents}/{seed}/{percent}")
    j = max(1, size // 10)
    meet = (size // 2 + rng.randint(-j, j), size // 2 + rng.randint(-j, j))
    cells = [(r, c) for r in range(size) for c in range(size)]
    chosen = [meet]
    starts = tuple(_spread(rng, cells, chosen) for _ in range(n_agents))
    goals = tuple(_spread(rng, cells, chosen) for _ in range(n_agents))
    free = set(cells)
    wall_set: set[Cell] = set()
    features = set(chosen)
    order = [x for x in cells if x not in features]
    rng.shuffle(order)
    target = round(percent / 100 * size * size)
    for cell in order:
        if len(wall_set) == target:
            break
        free.discard(cell)
        if _splits(free, cell):
            probe = GridMap("probe", "rendezvous", size, size, frozenset(wall_set | {cell}), ())
            if len(reachable(probe, meet)) != len(free):
                free.add(cell)
                continue
        wall_set.add(cell)
    m = GridMap(
        generated_name("rendezvous", size, n_agents, seed, percent / 100), "rendezvous", size,
        size, frozenset(wall_set), starts, rendezvous=meet, goals=goals,
    )
    check_solvable(m)
    return m


def generated_name(
    task: str, size: int, n_agents: int | None = None, seed: int = 0, walls: float = 0.0
) -> str:
    """The name :func:`generated_map` turns back into this generator call."""
    if task == "three-buttons":
        return f"three-buttons-{size}" + (f"-s{seed}" if seed else "")
    if task == "rendezvous" and n_agents is not None:
        percent = round(walls * 100)
        return f"rendezvous-{size}x{n_agents}" + (f"-s{seed}" if seed else "") + (
            f"-w{percent}" if percent else ""
        )
    raise ValueError(f"no generated name for task {task!r} with n_agents={n_agents}")


def generated_map(name: str) -> GridMap | None:
    """The generated map called ``name`` (see the module doc), or None if ``name`` is not of
    that form. Raises ValueError when it is, but with arguments out of range."""
    if m := _THREE_BUTTONS_NAME.fullmatch(name):
        return three_buttons_map(int(m[1]), int(m[2] or 0))
    if m := _RENDEZVOUS_NAME.fullmatch(name):
        return rendezvous_map(int(m[1]), int(m[2]), int(m[3] or 0), int(m[4] or 0) / 100)
    return None
