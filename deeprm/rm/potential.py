"""The potential of each RM state, for reward shaping from the RM.

``value`` (:func:`rm_potential`): value iteration over the RM's own graph (Camacho et al.,
IJCAI 2019; Toro Icarte et al., JAIR 2022, ``reward_machines``' ``use_rs``): with the RM's
reward (1 on entering uA) and discount gamma,

    Phi(uA) = 0,    Phi(u) = max over edges u -> u' of  delta_r(u, u') + gamma Phi(u')

so Phi(u) = gamma^(d(u) - 1) for the d(u) edges from u to uA on the shortest path, and 0
where uA cannot be reached. Shaping a step's reward to ``r + gamma Phi(u') - Phi(u)``
(``Phi`` = 0 once the episode stops) keeps the optimal policies (Ng et al., 1999): the
shaped optimal Q-function is the unshaped one minus Phi(u). With this potential an edge
taken towards uA is shaped to about 0 (gamma * gamma^(d-2) - gamma^(d-1)): only the time
spent in u costs, (1 - gamma) Phi(u) per step.

``progress`` (:func:`progress_potential`): ``Phi(u) = -d(u)``, minus the number of edges
from u to uA (``-|U|`` where uA cannot be reached), so an edge towards uA is shaped to about
+1 and one away from it to about -1: a reward for each sub-goal of the RM (e.g. arriving
on the rendezvous cell), where the task's own reward comes only at its end. The optimal
policies are kept as for any potential.
"""

from __future__ import annotations

from deeprm.rm.machine import RewardMachine


def rm_potential(rm: RewardMachine, gamma: float) -> list[float]:
    """Phi(u) for each state index of ``rm`` (module docstring)."""
    phi = [0.0] * rm.n_states
    final = rm.index(rm.uA)
    for _ in range(rm.n_states):
        new = list(phi)
        for edge in rm.edges:
            src, dst = rm.index(edge.src), rm.index(edge.dst)
            reward = 1.0 if dst == final and src != final else 0.0
            new[src] = max(new[src], reward + gamma * (0.0 if dst == final else phi[dst]))
        if new == phi:
            break
        phi = new
    phi[final] = 0.0
    return phi


def progress_potential(rm: RewardMachine) -> list[float]:
    """Phi(u) = -d(u) for each state index of ``rm`` (module docstring)."""
    final = rm.index(rm.uA)
    dist: dict[int, int] = {final: 0}
    frontier = [final]
    while frontier:  # breadth-first search backwards from uA
        nxt = []
        for edge in rm.edges:
            src, dst = rm.index(edge.src), rm.index(edge.dst)
            if dst in frontier and src not in dist:
                dist[src] = dist[dst] + 1
                nxt.append(src)
        frontier = nxt
    return [-float(dist.get(u, rm.n_states)) if u != final else 0.0
            for u in range(rm.n_states)]


POTENTIALS = ("value", "progress")


def potential(rm: RewardMachine, kind: str, gamma: float) -> list[float]:
    """The potential of kind ``value`` or ``progress`` (module docstring)."""
    if kind == "value":
        return rm_potential(rm, gamma)
    if kind == "progress":
        return progress_potential(rm)
    raise ValueError(f"unknown potential {kind!r}; expected one of {POTENTIALS}")
