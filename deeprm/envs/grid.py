"""Pure batched grid movement: the five actions, slip, walls and per-agent doors.

Cells are flat indices ``row * width + col``; ``GridTensors`` precomputes, once per map, a
move table ``[H*W, 5]`` (walls and borders applied) so a batched move is one gather.

Actions (spec): up=0, right=1, down=2, left=3, none=4. A move is executed as intended
with probability ``1 - slip`` (0.98 in the paper); otherwise it turns 90 degrees, left or
right with ``slip / 2`` each, never backwards. ``none`` never slips. A move into a wall or
off the grid leaves the agent where it is. A closed door blocks only the agent it is for:
that agent stays put if its move would land on one of the door's tiles.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import torch

from deeprm.envs.layout import Cell, GridMap

UP, RIGHT, DOWN, LEFT, NONE = 0, 1, 2, 3, 4
N_ACTIONS = 5
DONE = "done"  # the proposition an RM reads as the env's own task being done (--rm none)
ACTION_NAMES = ("up", "right", "down", "left", "none")
_DELTAS = ((-1, 0), (0, 1), (1, 0), (0, -1), (0, 0))
DEFAULT_SLIP = 0.02  # the paper's p = 0.98 of moving as intended


class StepOut(NamedTuple):
    """What a pure dynamics step returns (``deeprm.envs.dynamics``)."""

    cells: torch.Tensor  # [B, N] long
    flags: torch.Tensor  # [B, F] bool
    label: torch.Tensor  # [B] long bitmask
    done: torch.Tensor  # [B] bool


def label_bits(events: list[torch.Tensor]) -> torch.Tensor:
    """Stack ``[B]`` bool event tensors (in proposition order) into one ``[B]`` bitmask."""
    out = events[0].long()
    for k, ev in enumerate(events[1:], start=1):
        out = out | (ev.long() << k)
    return out


@dataclass(frozen=True)
class GridTensors:
    """Device tensors of one map: ``move[cell, action] -> cell`` and cell coordinates."""

    height: int
    width: int
    move: torch.Tensor  # [H*W, 5] long
    rows: torch.Tensor  # [H*W] long
    cols: torch.Tensor  # [H*W] long

    @staticmethod
    def build(m: GridMap, device: torch.device | str = "cpu") -> GridTensors:
        h, w = m.height, m.width
        table = torch.empty(h * w, N_ACTIONS, dtype=torch.long)
        for r in range(h):
            for c in range(w):
                for a, (dr, dc) in enumerate(_DELTAS):
                    nr, nc = r + dr, c + dc
                    ok = 0 <= nr < h and 0 <= nc < w and (nr, nc) not in m.walls
                    table[r * w + c, a] = nr * w + nc if ok else r * w + c
        idx = torch.arange(h * w)
        return GridTensors(h, w, table.to(device), (idx // w).to(device), (idx % w).to(device))

    def cell(self, rc: Cell) -> int:
        return rc[0] * self.width + rc[1]

    def cell_mask(self, cells: frozenset[Cell] | set[Cell]) -> torch.Tensor:
        mask = torch.zeros(self.height * self.width, dtype=torch.bool)
        for rc in cells:
            mask[self.cell(rc)] = True
        return mask.to(self.move.device)

    def positions(self, cells: torch.Tensor) -> torch.Tensor:
        """Flat cells ``[...]`` -> ``(row, col)`` positions ``[..., 2]``."""
        return torch.stack((self.rows[cells], self.cols[cells]), dim=-1)

    def cells_of(self, positions: torch.Tensor) -> torch.Tensor:
        """``(row, col)`` positions ``[..., 2]`` -> flat cells ``[...]``."""
        return positions[..., 0] * self.width + positions[..., 1]


def slip_actions(actions: torch.Tensor, u_slip: torch.Tensor, slip: float) -> torch.Tensor:
    """Executed actions: intended w.p. ``1-slip``, else a 90-degree turn (``slip/2`` each).

    ``u_slip`` holds uniforms in [0, 1) of the same shape as ``actions``.
    """
    if slip <= 0.0:
        return actions
    turn = torch.where(u_slip < 1.0 - slip / 2, 3, 1)  # left turn = +3, right turn = +1 (mod 4)
    turned = torch.remainder(actions + turn, 4)
    return torch.where((u_slip < 1.0 - slip) | (actions == NONE), actions, turned)


def apply_doors(
    cells: torch.Tensor,
    candidate: torch.Tensor,
    door_tiles: torch.Tensor,
    door_open: torch.Tensor,
) -> torch.Tensor:
    """Keep an agent in place if it would land on a tile of its own closed door.

    ``door_tiles`` is ``[N, H*W]`` bool (agent i's door tiles; all False if it has none),
    ``door_open`` is ``[B, N]`` bool.
    """
    n = torch.arange(cells.shape[-1], device=cells.device)
    on_door = door_tiles[n, candidate]  # [B, N]
    return torch.where(on_door & ~door_open, cells, candidate)
