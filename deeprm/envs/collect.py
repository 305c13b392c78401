"""Example traces for RM induction: from the grid envs and from known RMs.

* :func:`collect_isolated`: episodes of one agent in its isolated env (teammates simulated),
  random actions by default; the traces a local RM is learnt from.
* :func:`collect_team`: team episodes under a noisy sub-goal policy
  (:class:`SubgoalPolicy`); the traces a *global* RM is learnt from.
(Label-level traces of a given RM, and random minimal RMs, are
:mod:`deeprm.induction.synthetic`'s.)

Episodes run batched with auto-reset: every env of the batch plays episodes one after the
other until exactly ``episodes`` have been started and finished (a finished env starts a new
episode only while some are still to start, so short and long episodes are not sampled
unevenly). Labels are recorded as one ``[B]`` tensor per step; an episode's trace is sliced
out of the stacked ``[T, B]`` array at the end, so the only Python work per episode is the
bookkeeping. An episode that ends with its task done (``terminated``) is a goal trace
(:meth:`TraceSet.add_goal`, which also adds its prefixes as incomplete), one cut off by the
step limit an incomplete trace. Labels keep their empty sets. The same seed gives the same
traces.

The stepping runs with one torch thread: per-step tensors are small (a few hundred envs),
so intra-op threads gain nothing and cost a wake-up per operation (measured in
docs/decisions.md).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass

import torch
from tensordict import TensorDictBase

from deeprm.envs.grid import N_ACTIONS, NONE, GridTensors
from deeprm.envs.isolated_env import IsolatedGridEnv
from deeprm.envs.layout import DOOR_BLOCKS, GridMap
from deeprm.envs.team_env import TeamGridEnv
from deeprm.induction.traces import Label, TraceSet
from deeprm.rm import bits_to_label

Policy = Callable[[TensorDictBase], torch.Tensor]
UNREACHABLE = 1 << 30

__all__ = ["SubgoalPolicy", "collect_isolated", "collect_team", "distances", "next_actions",
           "run_episodes"]


@contextmanager
def _one_thread() -> Iterator[None]:
    """Run the block with one torch intra-op thread (see the module docstring)."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(before)


@_one_thread()
def collect_isolated(m: GridMap, agent: int, episodes: int, *, batch: int = 256,
                     max_steps: int = 1000, seed: int = 0,
                     policy: Policy | None = None, labelling: str = "gated") -> TraceSet:
    """Traces of ``episodes`` episodes of agent ``agent`` (0-indexed) in its isolated env,
    labels over its local propositions. ``policy(td) -> actions [B]`` (default: uniformly
    random actions) sees the env's tensordict (``observation``, ``state``, ...).
    ``labelling``: the env's labelling function (``deeprm.envs.dynamics.LABELLINGS``)."""
    env = IsolatedGridEnv(m, agent, batch_size=min(batch, max(episodes, 1)),
                          max_steps=max_steps, seed=seed, labelling=labelling)
    if policy is None:
        gen = torch.Generator().manual_seed(seed)
        b = env.batch_size[0]

        def policy(td: TensorDictBase) -> torch.Tensor:
            return torch.randint(0, N_ACTIONS, (b,), generator=gen)

    return _run(env, episodes, policy, "action")


@_one_thread()
def collect_team(m: GridMap, episodes: int, *, epsilon: float = 0.3, batch: int = 256,
                 max_steps: int = 1000, seed: int = 0, labelling: str = "gated") -> TraceSet:
    """Team traces (labels over the team propositions; goal: the team task is complete) of
    ``episodes`` episodes under :class:`SubgoalPolicy` with random-action rate ``epsilon``,
    in the team env with labelling function ``labelling``."""
    env = TeamGridEnv(m, batch_size=min(batch, max(episodes, 1)), max_steps=max_steps,
                      seed=seed, labelling=labelling)
    pol = SubgoalPolicy(m, epsilon, seed=seed)
    return _run(env, episodes, lambda td: pol(td["cells"], td["flags"]), ("agents", "action"))


def _run(env: IsolatedGridEnv | TeamGridEnv, episodes: int, policy: Policy,
         action_key: str | tuple[str, str]) -> TraceSet:
    """Play ``episodes`` episodes on the batched ``env`` (see the module docstring)."""
    if episodes < 0:
        raise ValueError(f"episodes must be >= 0, got {episodes}")
    out = TraceSet(env.propositions)
    b = env.batch_size[0]
    active = torch.arange(b) < episodes  # envs whose current episode is recorded
    started, finished = min(b, episodes), 0
    start = torch.zeros(b, dtype=torch.long)  # step at which each env's episode began
    labels: list[torch.Tensor] = []
    ends: list[tuple[int, int, int, bool]] = []  # (env, first step, end step, goal)
    td = env.reset()
    t = 0
    while finished < episodes:
        td.set(action_key, policy(td))
        td, td_next = env.step_and_maybe_reset(td)
        nxt = td["next"]
        labels.append(nxt["label"])
        t += 1
        ended = (nxt["done"].reshape(b) & active).nonzero()[:, 0]
        if ended.numel():
            goal = nxt["terminated"].reshape(b)[ended].tolist()
            for env_id, g in zip(ended.tolist(), goal, strict=True):
                ends.append((env_id, int(start[env_id]), t, bool(g)))
                finished += 1
                if started < episodes:
                    started += 1
                else:
                    active[env_id] = False
            start[ended] = t
        td = td_next
    if ends:
        _record(out, torch.stack(labels).tolist(), ends)
    return out


def _record(out: TraceSet, steps: list[list[int]], ends: list[tuple[int, int, int, bool]]
            ) -> None:
    """Add each episode's trace (a column slice of the ``[T][B]`` label bitmasks)."""
    props = out.propositions
    assert props is not None
    cache: dict[int, Label] = {}

    def label(bits: int) -> Label:
        if bits not in cache:
            cache[bits] = bits_to_label(bits, props)
        return cache[bits]

    for env_id, first, end, goal in ends:
        trace = [label(steps[k][env_id]) for k in range(first, end)]
        if goal:
            out.add_goal(trace)
        else:
            out.add_incomplete(trace)


@dataclass(frozen=True)
class _Targets:
    """Per agent, the sub-goal cells it walks to, chosen by the progress flags."""

    cells: list[list[tuple[int, int]]]  # agent -> its targets, in order of progress
    progress_flag: list[int | None]  # agent -> flag that moves it to its second target
    door_flag: list[int | None]  # agent -> flag that opens its door

    @staticmethod
    def of(m: GridMap) -> _Targets:
        """The sub-goals of :class:`SubgoalPolicy` on ``m``, by the team env's flags (the
        flags read here have the same index under both labellings)."""
        if m.task == "three-buttons":
            b = m.buttons
            assert m.goal is not None
            # flags: yellow, green, red, a2_on_red, a3_on_red, goal; doors: A1 red, A2
            # yellow, A3 green
            return _Targets([[b["yellow"], m.goal], [b["green"], b["red"]], [b["red"]]],
                            [0, 1, None], [2, 0, 1])
        assert m.rendezvous is not None
        n = m.n_agents  # flags: a{i}_on_w (n), rendezvous, a{i}_at_goal (n)
        return _Targets([[m.rendezvous, g] for g in m.goals], [n] * n, [None] * n)


class SubgoalPolicy:
    """A noisy sub-goal team policy that completes the tasks often, for team traces.

    Each agent walks a shortest path to its current sub-goal and, with probability
    ``epsilon``, takes a uniformly random action instead (so agents also step off the red
    button or W and back: the traces hold ``a2lr``/``a3lr``/``l_i`` events). Sub-goals:

    * ThreeButtons: A1 -> the yellow button until ``by`` (flag ``yellow``), then G;
      A2 -> the green button until ``bg``, then the red button; A3 -> the red button.
    * Rendezvous: every agent -> W until ``r`` (flag ``rendezvous``), then its own goal.

    Shortest paths come from breadth-first search over cells (walls respected; one level
    per vectorised relaxation of the move table, :func:`distances`). While an agent's door is
    closed its tiles are walls: if the sub-goal is still reachable the agent takes that
    path, else it walks its door-open path and waits (``none``) in front of the door.
    Everything is precomputed as next-action tables ``[agent, target, door open, cell]``,
    so acting is one gather. Door and target choice read the env's flags before the step,
    as the dynamics do.
    """

    def __init__(self, m: GridMap, epsilon: float = 0.3, seed: int = 0) -> None:
        if not 0.0 <= epsilon <= 1.0:
            raise ValueError(f"epsilon must be in [0, 1], got {epsilon}")
        self.epsilon = float(epsilon)
        self.gen = torch.Generator().manual_seed(seed)
        self.targets = _Targets.of(m)
        self.grid = g = GridTensors.build(m)
        n, hw = m.n_agents, m.height * m.width
        k = max(len(ts) for ts in self.targets.cells)
        self.table = torch.full((n, k, 2, hw), NONE, dtype=torch.long)
        doors = {DOOR_BLOCKS[colour]: tiles for colour, tiles in m.doors.items()}
        for i, cells in enumerate(self.targets.cells):
            door = g.cell_mask(doors.get(i, frozenset()))
            for j, target in enumerate(cells):
                t = g.cell(target)
                open_next = next_actions(g.move, t)
                closed_next = next_actions(g.move, t, blocked=door)
                # unreachable behind the closed door: approach it, then wait
                approach = torch.where(door[g.move[torch.arange(hw), open_next]], NONE,
                                       open_next)
                reach = distances(g.move, t, blocked=door) < UNREACHABLE
                self.table[i, j, 1] = open_next
                self.table[i, j, 0] = torch.where(reach, closed_next, approach)
        self._agents = torch.arange(n)
        self._progress, self._no_progress = _flag_index(self.targets.progress_flag)
        self._door, self._no_door = _flag_index(self.targets.door_flag)

    def target_index(self, flags: torch.Tensor) -> torch.Tensor:
        """``[B, N]`` long: which of its sub-goals each agent walks to."""
        return (flags[:, self._progress] & ~self._no_progress).long()

    def door_open(self, flags: torch.Tensor) -> torch.Tensor:
        """``[B, N]`` long: 1 where the agent's door is open (or it has none)."""
        return (flags[:, self._door] | self._no_door).long()

    def __call__(self, cells: torch.Tensor, flags: torch.Tensor) -> torch.Tensor:
        """Intended actions ``[B, N]`` for agents at ``cells [B, N]`` with ``flags [B, F]``."""
        greedy = self.table[self._agents, self.target_index(flags), self.door_open(flags), cells]
        explore = torch.rand(cells.shape, generator=self.gen) < self.epsilon
        noise = torch.randint(0, N_ACTIONS, cells.shape, generator=self.gen)
        return torch.where(explore, noise, greedy)


def _flag_index(flags: list[int | None]) -> tuple[torch.Tensor, torch.Tensor]:
    """Per agent, a flag column to read (0 where None) and whether it was None."""
    return (torch.tensor([0 if f is None else f for f in flags]),
            torch.tensor([f is None for f in flags]))


def distances(move: torch.Tensor, target: int, blocked: torch.Tensor | None = None
              ) -> torch.Tensor:
    """``[H*W]`` fewest moves from each cell to ``target`` (``UNREACHABLE`` if none) on the
    move table ``[H*W, 5]``; ``blocked`` cells (``[H*W]`` bool) cannot be entered."""
    hw = move.shape[0]
    if blocked is None:
        blocked = torch.zeros(hw, dtype=torch.bool)
    dist = torch.full((hw,), UNREACHABLE, dtype=torch.long)
    dist[target] = 0
    step = torch.where(blocked[move[:, :4]], torch.arange(hw)[:, None], move[:, :4])
    while True:  # Bellman-Ford relaxation over the moves
        new = torch.minimum(dist, dist[step].min(-1).values + 1)
        if torch.equal(new, dist):
            return dist
        dist = new


def next_actions(move: torch.Tensor, target: int, blocked: torch.Tensor | None = None
                 ) -> torch.Tensor:
    """``[H*W]`` first action of a shortest path to ``target`` (lowest action on ties;
    ``none`` on the target and where it is unreachable)."""
    hw = move.shape[0]
    dist = distances(move, target, blocked)
    if blocked is None:
        blocked = torch.zeros(hw, dtype=torch.bool)
    after = torch.where(blocked[move[:, :4]], UNREACHABLE, dist[move[:, :4]])
    best = after.argmin(-1)
    here = torch.arange(hw)
    stuck = (dist == 0) | (dist >= UNREACHABLE) | (move[here, best] == here)
    return torch.where(stuck, NONE, best)


def run_episodes(env: IsolatedGridEnv | TeamGridEnv, episodes: int, policy: Policy,
                 action_key: str | tuple[str, str] = "action") -> TraceSet:
    """The traces of ``episodes`` episodes of ``policy`` on the batched ``env`` (any
    labelling): ``policy(td)`` returns the actions to write under ``action_key``."""
    return _run(env, episodes, policy, action_key)
