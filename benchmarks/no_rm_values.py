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

``--boltzmann BETA`` also evaluates the team (``--episodes``, slips on) with the original
code's test policy, a softmax of ``BETA * Q`` (Neary et al. test with their exploration,
beta = 50), beside our greedy one: where the Q-values are flat, that policy is close to a
random walk.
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
from deeprm.training.evaluate import evaluate_team
from deeprm.training.run import Run
from deeprm.training.team_learners import TeamDeepQ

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


class Boltzmann:
    """A team learner's ``greedy`` replaced by sampling from ``softmax(beta * Q)``."""

    def __init__(self, learner: TeamDeepQ, beta: float, seed: int = 0) -> None:
        self.learner, self.beta = learner, beta
        self.gen = torch.Generator().manual_seed(seed)

    @torch.no_grad()
    def greedy(self, obs: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        q = self.learner.net(obs)  # [N, B, U, A]
        q_u = torch.gather(q, 2, u[..., None, None].expand(*u.shape, 1, q.shape[-1]))
        probs = torch.softmax(self.beta * q_u.squeeze(2), -1)
        return torch.multinomial(probs.reshape(-1, probs.shape[-1]), 1,
                                 generator=self.gen).reshape(u.shape)


def team_success(run: Run, learner: TeamDeepQ | Boltzmann, episodes: int) -> tuple[float, float]:
    cfg = run.cfg
    res = evaluate_team(run.map, learner, run.team.tracker.trms, episodes=episodes,
                        max_steps=cfg.evaluation.eval_max_steps, seed=12_345,
                        labelling=cfg.env.labelling, slip=cfg.env.slip, device=run.device)
    return res.team_success, res.team_steps


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs", nargs="+", type=Path)
    ap.add_argument("--boltzmann", type=float, default=None, metavar="BETA")
    ap.add_argument("--episodes", type=int, default=100)
    a = ap.parse_args(argv)
    for run_dir in a.runs:
        missing = [f for f in ("config.json", checkpoint.NAME, "last_eval.json")
                   if not (run_dir / f).is_file()]
        if missing:
            print(f"{run_dir}: not a finished run directory (no {', '.join(missing)})",
                  file=sys.stderr)
            return 2
        try:
            cfg = Config.load(run_dir / "config.json")
        except ValueError as err:
            print(err, file=sys.stderr)
            return 2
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
        if a.boltzmann is not None:
            for name, pol in (("greedy", run.team.learner),
                              (f"softmax(beta={a.boltzmann:g} Q)",
                               Boltzmann(run.team.learner, a.boltzmann))):
                ok, steps = team_success(run, pol, a.episodes)
                print(f"team test, {name}: success {ok:.2f}, steps {steps:.1f} "
                      f"({a.episodes} episodes)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
