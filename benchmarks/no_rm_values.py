"""Why no-RM agents do (or do not) solve ThreeButtons: their Q-values along the memoryless path.

    python benchmarks/no_rm_values.py RUN_DIR [RUN_DIR ...]   # finished three-buttons runs

ThreeButtons has a policy over positions alone that solves it (no memory of the task's
progress): A1 walks over yellow, then to the red door, pushes against it until it opens and
walks to the goal; A2 walks to green, then onto red and stays; A3 walks onto red and stays.
For each agent of each run this prints, cell by cell along that path (the shortest path
through the agent's waypoints on the walls, doors ignored), the path's action, the greedy
action of the agent's Q-function in u0 (with ``--rm none`` its only state before uA) and
both Q-values, and where the team's greedy evaluation episode left the agent: the first
cell where the greedy action leaves the path is where the memoryless policy is lost.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import deque
from pathlib import Path

import torch

from deeprm.config import Config
from deeprm.envs.layout import GridMap
from deeprm.training import checkpoint
from deeprm.training.run import Run

MOVES = ((-1, 0), (0, 1), (1, 0), (0, -1))  # up, right, down, left; 4 = none
NAMES = ("up", "right", "down", "left", "none")
WAYPOINTS = {0: ("yellow", "goal"), 1: ("green", "red"), 2: ("red",)}  # then stay


def shortest(m: GridMap, src: tuple[int, int], dst: tuple[int, int]) -> list[tuple[int, int]]:
    """Cells from ``src`` to ``dst`` (both included) by breadth-first search on the walls."""
    prev: dict[tuple[int, int], tuple[int, int] | None] = {src: None}
    todo = deque([src])
    while todo:
        cell = todo.popleft()
        if cell == dst:
            break
        for dr, dc in MOVES:
            nxt = (cell[0] + dr, cell[1] + dc)
            if (0 <= nxt[0] < m.height and 0 <= nxt[1] < m.width and nxt not in m.walls
                    and nxt not in prev):
                prev[nxt] = cell
                todo.append(nxt)
    path, cell = [], dst
    while cell is not None:
        path.append(cell)
        cell = prev[cell]
    return path[::-1]


def memoryless_path(m: GridMap, agent: int) -> list[tuple[tuple[int, int], int]]:
    """``(cell, action)`` pairs of agent ``agent``'s memoryless path, ending with none."""
    cells = [m.starts[agent]]
    for name in WAYPOINTS[agent]:
        target = m.goal if name == "goal" else m.buttons[name]
        cells += shortest(m, cells[-1], target)[1:]
    steps = []
    for here, there in zip(cells, cells[1:], strict=False):
        move = (there[0] - here[0], there[1] - here[1])
        steps.append((here, MOVES.index(move)))
    return steps + [(cells[-1], 4)]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs", nargs="+", type=Path)
    a = ap.parse_args(argv)
    for run_dir in a.runs:
        cfg = Config.load(run_dir / "config.json")
        if not cfg.task.startswith("three-buttons") or cfg.agent != "deep":
            print(f"{run_dir}: needs a deep three-buttons run", file=sys.stderr)
            return 2
        run = Run(cfg.replace(rerun="off"), run_dir)
        state, _ = checkpoint.load(run_dir)
        run.load_state_dict(state)
        last = json.loads((run_dir / "last_eval.json").read_text())
        print(f"\n{run_dir} (step {state['step']}, RM {cfg.rm}; last evaluation: "
              f"{'success' if last['success'] else 'failure'} in {last['steps']} steps)")
        for i in range(run.map.n_agents):
            path = memoryless_path(run.map, i)
            obs = torch.tensor([[c for c, _ in path]] * run.map.n_agents)
            with torch.no_grad():
                q = run.team.learner.net(obs)[i, :, 0]  # [len(path), A] in u0
            end = tuple(last["positions"][-1][i])
            print(f"A{i + 1}: memoryless path of {len(path) - 1} moves; "
                  f"the evaluation left it at {end}")
            print("  cell      path   greedy  Q(path)  Q(greedy)")
            for (cell, act), qs in zip(path, q, strict=True):
                g = int(qs.argmax())
                mark = "" if g == act else "   <- leaves the path"
                print(f"  {str(cell):9} {NAMES[act]:6} {NAMES[g]:7} {float(qs[act]):7.4f}  "
                      f"{float(qs[g]):8.4f}{mark}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
