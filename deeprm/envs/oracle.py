"""Exact oracles: the fewest team steps to the goal, without slips.

* :func:`joint_bfs` is breadth-first search over the joint state (every agent's cell and
  the progress flags), expanding all ``5**N`` joint actions with the reference dynamics.
  It is the definition, feasible on small maps and teams (ThreeButtons 10x10, Rendezvous
  N <= 3 on 10x10).
* :func:`structured` is exact on every map: agents interact only through the events, every
  event fires on the first step its gate allows once its agent stands on its cell, and
  every agent may wait; so event times chain through per-agent earliest-arrival searches
  over (cell, time) with the doors' opening times. It scales to 50x50 maps and 20 agents.
  Tests check it against :func:`joint_bfs` where both run.
* :func:`optimal_steps` picks joint BFS when the joint space is small, else structured.
* :func:`unreachable` says why a map cannot be solved (the leg of :func:`structured` that
  never arrives), in milliseconds and without torch: map loading rejects such maps with it.
  (torch is imported by the searches that need it, so that this module loads without it.)
"""

from __future__ import annotations

import itertools
from typing import TYPE_CHECKING

from deeprm.envs.layout import DOOR_BLOCKS, Cell, GridMap, reachable

if TYPE_CHECKING:
    import torch

    from deeprm.envs.grid import GridTensors

NEVER = 10**9


class Unsolvable(ValueError):
    """The team task cannot be completed on this map."""


def joint_bfs(m: GridMap, max_states: int = 20_000_000, chunk: int = 1 << 20) -> int:
    """Fewest team steps to the goal by BFS over the joint (cells, flags) state."""
    import torch

    from deeprm.envs.dynamics import make_dynamics
    from deeprm.envs.grid import N_ACTIONS

    dyn = make_dynamics(m, slip=0.0)
    n, hw = dyn.n_movers, m.height * m.width
    f = len(dyn.flag_names)
    if hw**n * 2**f >= 2**62:
        raise ValueError(f"joint state of {m.name!r} too large to encode for BFS")
    cell_w = torch.tensor([hw**i for i in range(n)])
    flag_w = 1 << torch.arange(f)

    def key(cells: torch.Tensor, flags: torch.Tensor) -> torch.Tensor:
        return (flags.long() * flag_w).sum(-1) * hw**n + (cells * cell_w).sum(-1)

    joint = torch.tensor(list(itertools.product(range(N_ACTIONS), repeat=n)))  # [5^n, n]
    cells, flags = dyn.initial(1)
    visited = key(cells, flags)
    frontier = (cells, flags)
    per = max(1, chunk // len(joint))
    for depth in itertools.count(1):
        new_c, new_f = [], []
        for i in range(0, frontier[0].shape[0], per):
            c, fl = frontier[0][i : i + per], frontier[1][i : i + per]
            c = c.repeat_interleave(len(joint), 0)
            fl = fl.repeat_interleave(len(joint), 0)
            a = joint.repeat(c.shape[0] // len(joint), 1)
            out = dyn.step(c, fl, a, torch.zeros(a.shape), torch.ones(a.shape[0]))
            if out.done.any():
                return depth
            new_c.append(out.cells)
            new_f.append(out.flags)
        cells, flags = torch.cat(new_c), torch.cat(new_f)
        k = key(cells, flags)
        k, first = _unique_first(k)
        fresh = ~torch.isin(k, visited)
        if not fresh.any():
            raise Unsolvable(f"map {m.name!r}: the team goal is unreachable")
        visited = torch.cat([visited, k[fresh]])
        if visited.numel() > max_states:
            raise ValueError(f"joint BFS on {m.name!r} exceeded {max_states} states")
        idx = first[fresh]
        frontier = (cells[idx], flags[idx])
    raise AssertionError("unreachable")


def _unique_first(k: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    import torch

    uniq, inv = torch.unique(k, return_inverse=True)
    first = torch.full((uniq.numel(),), k.numel(), dtype=torch.long)
    first.scatter_reduce_(0, inv, torch.arange(k.numel()), reduce="amin")
    return uniq, first


def earliest_arrival(
    grid: GridTensors,
    start: Cell,
    target: Cell,
    t0: int = 0,
    door: frozenset[Cell] = frozenset(),
    door_opens: int = 0,
) -> int:
    """First step ``t > t0`` (or ``t0`` if already there) at which an agent that is on
    ``start`` after step ``t0`` can be on ``target``, if the tiles of ``door`` can only be
    entered at steps ``>= door_opens``. Returns ``NEVER`` if unreachable."""
    import torch

    from deeprm.envs.grid import N_ACTIONS

    if start == target:
        return t0
    hw = grid.height * grid.width
    blocked, move = grid.cell_mask(door).cpu(), grid.move.cpu()
    here = torch.zeros(hw, dtype=torch.bool)
    here[grid.cell(start)] = True
    goal, t = grid.cell(target), t0
    while True:
        t += 1
        src = here.nonzero()[:, 0]
        dst = move[src].reshape(-1)
        if t < door_opens:
            dst = torch.where(blocked[dst], src.repeat_interleave(N_ACTIONS), dst)
        nxt = torch.zeros(hw, dtype=torch.bool)
        nxt[dst] = True
        if nxt[goal]:
            return t
        if torch.equal(nxt, here):  # nothing new reachable until the door opens, if ever
            if t >= door_opens or not door or door_opens >= NEVER:
                return NEVER
            t = door_opens - 1
        here = nxt


def structured(m: GridMap) -> int:
    """Fewest team steps by chaining per-agent earliest arrivals (exact; see module)."""
    from deeprm.envs.grid import GridTensors

    grid = GridTensors.build(m)
    if m.task == "rendezvous":
        w = m.rendezvous
        t_all = max(max(earliest_arrival(grid, s, w), 1) for s in m.starts)
        t_goal = max(max(earliest_arrival(grid, w, g), 2) for g in m.goals)
        total = t_all + t_goal
    else:
        doors = {DOOR_BLOCKS[c]: tiles for c, tiles in m.doors.items()}
        b = m.buttons
        a1, a2, a3 = m.starts
        t_by = earliest_arrival(grid, a1, b["yellow"], door=doors[0], door_opens=NEVER)
        t_bg = max(earliest_arrival(grid, a2, b["green"], door=doors[1],
                                    door_opens=_after(t_by)), _after(t_by))
        t2 = max(earliest_arrival(grid, b["green"], b["red"], t_bg), _after(t_bg))
        t3 = max(earliest_arrival(grid, a3, b["red"], door=doors[2],
                                  door_opens=_after(t_bg)), _after(t_bg))
        t_br = _after(max(t2, t3))
        total = max(earliest_arrival(grid, b["yellow"], m.goal, t_by, door=doors[0],
                                     door_opens=_after(t_br)), _after(t_br))
    if total >= NEVER:
        raise Unsolvable(f"map {m.name!r}: the team goal is unreachable")
    return total


def unreachable(m: GridMap) -> tuple[str, Cell] | None:
    """Why the team task of ``m`` cannot be done, and the cell no agent gets to; None if it
    can. The legs of :func:`structured`, without the times: a door that opens at all is
    open in the end, so each leg is a search over the cells, walls (and, for A1's way to
    yellow, A1's red door, which opens only after yellow) in the way. :func:`structured`
    raises :class:`Unsolvable` exactly when this is not None (tests check)."""
    if m.task == "rendezvous":
        w = m.rendezvous
        for i, s in enumerate(m.starts):
            if w not in reachable(m, s):
                return f"agent {i + 1} cannot reach the rendezvous cell W {w} from its start {s}", w
        around = reachable(m, w)
        for i, g in enumerate(m.goals):
            if g not in around:
                return f"agent {i + 1} cannot reach its goal {g} from the rendezvous cell W {w}", g
        return None
    b, (a1, a2, a3) = m.buttons, m.starts
    shut = [t for colour, tiles in m.doors.items() if DOOR_BLOCKS[colour] == 0 for t in tiles]
    legs = ((1, a1, "its start", b["yellow"], "the yellow button", shut),
            (2, a2, "its start", b["green"], "the green button", ()),
            (2, b["green"], "the green button", b["red"], "the red button", ()),
            (3, a3, "its start", b["red"], "the red button", ()),
            (1, b["yellow"], "the yellow button", m.goal, "the goal G", ()))
    for agent, src, src_name, dst, dst_name, blocked in legs:
        if dst not in reachable(m, src, blocked):
            closed = " with its door closed (the red door opens after yellow)" if blocked else ""
            return f"A{agent} cannot reach {dst_name} {dst} from {src_name} {src}{closed}", dst
    return None


def _after(t: int) -> int:
    return NEVER if t >= NEVER else t + 1


def joint_bfs_feasible(m: GridMap, limit: float = 2e6) -> bool:
    """Whether the joint position space is small enough for :func:`joint_bfs`."""
    return (m.height * m.width) ** m.n_agents <= limit


def optimal_steps(m: GridMap, method: str = "auto") -> int:
    """Fewest team steps to the goal without slips (``method``: auto, bfs, structured)."""
    if method == "auto":
        method = "bfs" if joint_bfs_feasible(m) else "structured"
    if method == "bfs":
        return joint_bfs(m)
    if method == "structured":
        return structured(m)
    raise ValueError(f"unknown oracle method {method!r}; expected auto, bfs or structured")
