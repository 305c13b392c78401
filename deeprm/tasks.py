"""The two cooperative tasks' proposition sets, in the original event names.

Bit ``k`` of a label bitmask is ``team_propositions(task, n)[k]``. Local proposition
sets (what agent ``i`` observes, paper Sec. 2.2.3) are subsets of the team set.

Paper name / original event name:

* ThreeButtons: Y_B ``by``, G_B ``bg``, A2^R ``a2br``, A2^notR ``a2lr``, A3^R ``a3br``,
  A3^notR ``a3lr``, R_B ``br``, Goal ``g``.
* Rendezvous (agent ``i`` 1-indexed): R_i ``r{i}``, notR_i ``l{i}``, R ``r``, G_i ``g{i}``.
"""

from __future__ import annotations

from typing import Literal

TaskName = Literal["three-buttons", "rendezvous"]
TASKS: tuple[str, ...] = ("three-buttons", "rendezvous")

THREE_BUTTONS_PROPS: tuple[str, ...] = ("by", "bg", "a2br", "a2lr", "a3br", "a3lr", "br", "g")
THREE_BUTTONS_LOCAL: tuple[tuple[str, ...], ...] = (
    ("by", "br", "g"),
    ("by", "bg", "a2br", "a2lr", "br"),
    ("bg", "a3br", "a3lr", "br"),
)
MAX_RENDEZVOUS_AGENTS = 20  # 3N+1 propositions must fit an int64 bitmask


def _check(task: str, n_agents: int) -> None:
    if task == "three-buttons":
        if n_agents != 3:
            raise ValueError(f"three-buttons has exactly 3 agents, got {n_agents}")
    elif task == "rendezvous":
        if not 1 <= n_agents <= MAX_RENDEZVOUS_AGENTS:
            raise ValueError(
                f"rendezvous needs 1..{MAX_RENDEZVOUS_AGENTS} agents, got {n_agents}"
            )
    else:
        raise ValueError(f"unknown task {task!r}; expected one of {', '.join(TASKS)}")


def team_propositions(task: str, n_agents: int) -> tuple[str, ...]:
    """All propositions of the team task, in bitmask order."""
    _check(task, n_agents)
    if task == "three-buttons":
        return THREE_BUTTONS_PROPS
    n = range(1, n_agents + 1)
    return tuple(f"r{i}" for i in n) + tuple(f"l{i}" for i in n) + ("r",) + tuple(
        f"g{i}" for i in n
    )


def local_propositions(task: str, n_agents: int, agent: int) -> tuple[str, ...]:
    """Propositions agent ``agent`` (0-indexed) observes."""
    _check(task, n_agents)
    if not 0 <= agent < n_agents:
        raise ValueError(f"agent index {agent} out of range for {n_agents} agents")
    if task == "three-buttons":
        return THREE_BUTTONS_LOCAL[agent]
    i = agent + 1
    return (f"r{i}", f"l{i}", "r", f"g{i}")


def shared_propositions(task: str, n_agents: int, agent: int) -> tuple[str, ...]:
    """Agent ``agent``'s propositions that another agent also owns (the events that
    synchronise the team: ThreeButtons A1 ``by br``, Rendezvous ``r``)."""
    others = {p for i in range(n_agents) if i != agent
              for p in local_propositions(task, n_agents, i)}
    return tuple(p for p in local_propositions(task, n_agents, agent) if p in others)
