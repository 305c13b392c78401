"""The potential of each RM state, for reward shaping from the RM.

Value iteration over the RM's own graph (Camacho et al., IJCAI 2019; Toro Icarte et al.,
JAIR 2022, ``reward_machines``' ``use_rs``): with the RM's reward (1 on entering uA) and
discount gamma,

    Phi(uA) = 0,    Phi(u) = max over edges u -> u' of  delta_r(u, u') + gamma Phi(u')

so Phi(u) = gamma^(d(u) - 1) for the d(u) edges from u to uA on the shortest path, and 0
where uA cannot be reached. Shaping a step's reward to ``r + gamma Phi(u') - Phi(u)``
(``Phi`` = 0 once the episode stops) keeps the optimal policies (Ng et al., 1999): the
shaped optimal Q-function is the unshaped one minus Phi(u).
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
