"""Baseline for the throughput benchmark: one env at a time in plain Python.

This is how the original tabular code steps (per agent, per step: ``random.random()`` for the
slip, a set of forbidden transitions for walls, if-chains for the label). It implements the
same ThreeButtons rules as ``deeprm.envs.three_buttons`` (checked against it in the
benchmark's self-check), only to be timed.
"""

from __future__ import annotations

import random
from enum import Enum

import numpy as np

from deeprm.envs.layout import DOOR_BLOCKS, GridMap

_D = ((-1, 0), (0, 1), (1, 0), (0, -1), (0, 0))


class PythonThreeButtons:
    """Team ThreeButtons, one env, plain Python."""

    def __init__(self, m: GridMap, slip: float = 0.02, seed: int = 0) -> None:
        self.m, self.slip, self.rng = m, slip, random.Random(seed)
        self.doors = {DOOR_BLOCKS[c]: (c, tiles) for c, tiles in m.doors.items()}
        self.reset()

    def reset(self) -> None:
        self.pos = list(self.m.starts)
        self.flags = {"yellow": False, "green": False, "red": False, "reg2": False,
                      "reg3": False, "goal": False}

    def _move(self, i: int, a: int) -> tuple[int, int]:
        if a != 4:
            u = self.rng.random()
            if u >= 1 - self.slip:
                a = (a + (3 if u < 1 - self.slip / 2 else 1)) % 4
        r, c = self.pos[i]
        nr, nc = r + _D[a][0], c + _D[a][1]
        if not (0 <= nr < self.m.height and 0 <= nc < self.m.width) or (nr, nc) in self.m.walls:
            return r, c
        colour, tiles = self.doors.get(i, (None, ()))
        if colour and (nr, nc) in tiles and not self.flags[colour]:
            return r, c
        return nr, nc

    def step(self, actions: list[int]) -> tuple[list[str], bool]:
        f, b = self.flags, self.m.buttons
        self.pos = [self._move(i, a) for i, a in enumerate(actions)]
        p1, p2, p3 = self.pos
        label = []
        if not f["yellow"] and p1 == b["yellow"]:
            label.append("by")
        if f["yellow"] and not f["green"] and p2 == b["green"]:
            label.append("bg")
        if f["green"] and not f["red"]:
            on2, on3 = p2 == b["red"], p3 == b["red"]
            if f["reg2"] != on2:
                label.append("a2br" if on2 else "a2lr")
            if f["reg3"] != on3:
                label.append("a3br" if on3 else "a3lr")
            if f["reg2"] and f["reg3"] and on2 and on3:
                label.append("br")
        if f["red"] and not f["goal"] and p1 == self.m.goal:
            label.append("g")
        f["yellow"] |= "by" in label
        f["green"] |= "bg" in label
        f["red"] |= "br" in label
        f["reg2"] = (f["reg2"] or "a2br" in label) and "a2lr" not in label
        f["reg3"] = (f["reg3"] or "a3br" in label) and "a3lr" not in label
        f["goal"] |= "g" in label
        return label, f["goal"]


class OriginalStyleThreeButtons:
    """Team ThreeButtons stepped the way the original tabular code steps it.

    Per step and agent: a flat state index turned into (row, col) with numpy scalar ops, the
    action as an ``Enum``, a set of forbidden ``(row, col, action)`` transitions for walls
    and borders, ``random.random()`` for the slip, doors checked against the RM state, and
    the label computed from the RM state and applied event by event to a dict-based RM.
    """

    class Act(Enum):
        up, right, down, left, none = range(5)

    # team RM as the original keeps it: {u: {event: u'}}
    _RM = {0: {"by": 1}, 1: {"bg": 2}, 2: {"a2br": 3, "a3br": 4}, 3: {"a3br": 5, "a2lr": 2},
           4: {"a2br": 5, "a3lr": 2}, 5: {"a3lr": 3, "a2lr": 4, "br": 6}, 6: {"g": 7}}

    def __init__(self, m: GridMap, slip: float = 0.02, seed: int = 0) -> None:
        self.m, self.p, self.rng = m, 1 - slip, random.Random(seed)
        self.nr, self.nc = m.height, m.width
        self.forbidden = set()
        for r in range(self.nr):
            self.forbidden |= {(r, 0, self.Act.left), (r, self.nc - 1, self.Act.right)}
        for c in range(self.nc):
            self.forbidden |= {(0, c, self.Act.up), (self.nr - 1, c, self.Act.down)}
        for r, c in m.walls:
            self.forbidden |= {(r, c + 1, self.Act.left), (r, c - 1, self.Act.right),
                               (r + 1, c, self.Act.up), (r - 1, c, self.Act.down)}
        self.tiles = {k: list(v) for k, v in m.doors.items()}
        self.reset()

    def reset(self) -> None:
        self.s = [r * self.nc + c for r, c in self.m.starts]
        self.u = 0

    def _desc(self, s: int) -> tuple[int, int]:
        return int(np.floor_divide(s, self.nr)), int(np.mod(s, self.nc))

    def _next(self, s: int, a: int, i: int) -> int:
        check = self.rng.random()
        if check <= self.p or a == 4:
            a_ = a
        elif check <= self.p + (1 - self.p) / 2:
            a_ = (a + 3) % 4
        else:
            a_ = (a + 1) % 4
        act = self.Act(a_)
        row, col = self._desc(s)
        if (row, col, act) not in self.forbidden:
            row += (act == self.Act.down) - (act == self.Act.up)
            col += (act == self.Act.right) - (act == self.Act.left)
        closed = {0: ("red", self.u < 6), 1: ("yellow", self.u < 1), 2: ("green", self.u < 2)}
        colour, is_closed = closed[i]
        if is_closed and (row, col) in self.tiles[colour]:
            return s
        return row * self.nc + col

    def step(self, actions: list[int]) -> tuple[list[str], bool]:
        pairs = enumerate(zip(self.s, actions, strict=True))
        self.s = [self._next(s, a, i) for i, (s, a) in pairs]
        (r1, c1), (r2, c2), (r3, c3) = (self._desc(s) for s in self.s)
        b, u, label = self.m.buttons, self.u, []
        red = b["red"]
        if u == 0 and (r1, c1) == b["yellow"]:
            label.append("by")
        if u == 1 and (r2, c2) == b["green"]:
            label.append("bg")
        if u in (2, 4) and (r2, c2) == red:
            label.append("a2br")
        if u in (2, 3) and (r3, c3) == red:
            label.append("a3br")
        if u in (3, 5) and (r2, c2) != red:
            label.append("a2lr")
        if u in (4, 5) and (r3, c3) != red:
            label.append("a3lr")
        if u == 5 and (r2, c2) == red and (r3, c3) == red:
            label.append("br")
        if u == 6 and (r1, c1) == self.m.goal:
            label.append("g")
        for e in label:
            self.u = self._RM.get(self.u, {}).get(e, self.u)
        return label, self.u == 7
