"""Scripted play: run a joint-action sequence in the team env (or one agent's isolated env).

An actions file has one line per step; a line holds one action per agent, separated by
spaces: ``up right down left none`` (or ``u r d l n``, or ``0``-``4``). ``#`` starts a
comment; blank lines are skipped. Playing stops when the (sub-)task is done.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import torch

from deeprm.envs.grid import ACTION_NAMES, DEFAULT_SLIP
from deeprm.envs.isolated_env import IsolatedGridEnv
from deeprm.envs.layout import GridMap
from deeprm.envs.team_env import TeamGridEnv
from deeprm.rm.errors import read_text, text_lines, undecodable

_ALIASES = {name: i for i, name in enumerate(ACTION_NAMES)}
_ALIASES.update({name[0]: i for i, name in enumerate(ACTION_NAMES)})
_ALIASES.update({str(i): i for i in range(len(ACTION_NAMES))})


class ActionsError(ValueError):
    """A malformed actions file (message names file, line and problem)."""


def parse_actions(text: str, n_agents: int, source: str = "<actions>") -> list[list[int]]:
    """Parse an actions file into ``[step][agent]`` action indices."""
    steps = []
    for lineno, raw in enumerate(text_lines(text), start=1):
        words = raw.split("#", 1)[0].split()
        if not words:
            continue
        if len(words) != n_agents:
            raise ActionsError(
                f"{source}:{lineno}: expected {n_agents} action(s), one per agent, "
                f"got {len(words)}: {raw.strip()[:80]!r}"
            )
        row = []
        for w in words:
            if w.lower() not in _ALIASES:
                raise ActionsError(
                    f"{source}:{lineno}: unknown action {w[:40]!r} "
                    f"(expected one of {', '.join(ACTION_NAMES)}, their initials, or 0-4)"
                )
            row.append(_ALIASES[w.lower()])
        steps.append(row)
    if not steps:
        raise ActionsError(f"{source}: no actions found")
    return steps


@dataclass(frozen=True)
class PlayStep:
    t: int
    positions: list[list[int]]
    label: list[str]
    done: bool


def play(
    m: GridMap,
    actions: list[list[int]],
    *,
    isolated: int | None = None,
    slip: float = DEFAULT_SLIP,
    seed: int = 0,
    labelling: str = "gated",
) -> list[PlayStep]:
    """Run ``actions`` from the start; ``isolated`` is a 0-indexed agent or None (team);
    ``labelling`` one of ``deeprm.envs.dynamics.LABELLINGS``."""
    if isolated is None:
        env = TeamGridEnv(m, 1, slip=slip, seed=seed, labelling=labelling)
    else:
        env = IsolatedGridEnv(m, isolated, 1, slip=slip, seed=seed, labelling=labelling)
    td = env.reset()
    steps = []
    for t, row in enumerate(actions, start=1):
        a = torch.tensor([row])
        if isolated is None:
            td["agents", "action"] = a
        else:
            td["action"] = a[:, 0]
        nxt = env.step(td)["next"]
        cells = nxt["cells"] if isolated is None else env.decode(nxt["state"])[0]
        pos = env.grid.positions(cells[0])
        bits = int(nxt["label"][0])
        label = [p for k, p in enumerate(env.propositions) if bits >> k & 1]
        done = bool(nxt["terminated"][0])
        steps.append(PlayStep(t, pos.tolist(), label, done))
        if done:
            break
        td = nxt
    return steps


SCRIPTS = Path(__file__).resolve().parent / "scripts"  # shipped scripted episodes


def load_actions(path: str | Path, n_agents: int) -> list[list[int]]:
    """Read an actions file (module docstring); every problem is one ActionsError naming
    the file and, where there is one, the line."""
    p = Path(path)
    try:
        data = p.read_bytes()
    except OSError as e:
        raise ActionsError(f"{path}: cannot read actions file: {e.strerror}") from e
    try:
        text = read_text(data)
    except UnicodeDecodeError as e:
        line, col, byte = undecodable(data, e)
        raise ActionsError(f"{path}:{line}: not UTF-8 text ({byte} at column {col})") from None
    return parse_actions(text, n_agents, source=str(path))
