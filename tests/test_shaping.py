"""Reward shaping from the RM (``--shaping``): the potentials, the same greedy policy as
without shaping on a small task solved exactly, and potentials recomputed on a relearn."""

from __future__ import annotations

import pytest
import torch

from deeprm.config import Config
from deeprm.modules.team_qrm import team_targets
from deeprm.rm import RewardMachine
from deeprm.rm.library import task_rms
from deeprm.rm.machine import Edge
from deeprm.rm.potential import potential, progress_potential, rm_potential
from deeprm.rm.team_tensor import TeamRM
from deeprm.rm.tensor import TensorRM
from deeprm.training.team_learners import TeamDeepQ

# u0 -a-> u1 -b-> uA, and u1 -c-> u0 (a way back)
RM = RewardMachine(("a", "b", "c"), ("u0", "u1", "uA"), "u0", "uA",
                   (Edge("u0", "u1", ("a",)), Edge("u1", "uA", ("b",)),
                    Edge("u1", "u0", ("c", "!b"))))


def test_the_potential_is_the_discounted_distance_to_the_final_state():
    assert rm_potential(RM, 0.9) == pytest.approx([0.9, 1.0, 0.0])
    a2 = task_rms("three-buttons", 3)[1][1]  # a chain of four edges to uA
    phi = rm_potential(a2, 0.5)
    assert phi[a2.index("u0")] == pytest.approx(0.5 ** 3)
    assert phi[a2.index(a2.uA)] == 0.0
    assert rm_potential(RewardMachine.trivial(("a",)), 0.9) == [0.0, 0.0]  # uA unreachable


def test_the_progress_potential_is_minus_the_edges_to_the_final_state():
    assert progress_potential(RM) == [-2.0, -1.0, 0.0]
    a2 = task_rms("three-buttons", 3)[1][1]
    assert progress_potential(a2)[a2.index("u0")] == -4.0
    assert progress_potential(RewardMachine.trivial(("a",))) == [-2.0, 0.0]  # unreachable
    with pytest.raises(ValueError, match="unknown potential"):
        potential(RM, "nope", 0.9)


def solve(rm: TeamRM, gamma: float, sweeps: int = 300) -> torch.Tensor:
    """Exact Q-iteration on a corridor of 7 cells (actions left, stay, right; start 3):
    'a' on arriving at cell 0, 'b' at cell 6, 'c' at cell 3; returns Q [cells, U, 3]."""
    cells = torch.arange(7)
    nxt = torch.stack([(cells - 1).clamp(min=0), cells, (cells + 1).clamp(max=6)], 1)  # [7, 3]
    label = torch.zeros_like(nxt)
    label[nxt == 0], label[nxt == 6], label[nxt == 3] = 1, 2, 4
    q = torch.zeros(7, rm.capacity, 3)
    flat_next, flat_label = nxt.reshape(1, -1), label.reshape(1, -1)
    for _ in range(sweeps):
        target = team_targets(rm, q[flat_next[0]][None], flat_label,
                              torch.zeros_like(flat_label, dtype=torch.bool), gamma)
        q = target[0].reshape(7, 3, rm.capacity).transpose(1, 2)
    return q


@pytest.mark.parametrize("kind", ["value", "progress"])
def test_shaping_keeps_the_greedy_policy_of_the_exact_solution(kind):
    gamma = 0.9
    plain = solve(TeamRM([TensorRM(RM)]), gamma)
    shaped = solve(TeamRM([TensorRM(RM)], shaping_gamma=gamma, shaping_potential=kind), gamma)
    phi = torch.tensor(potential(RM, kind, gamma))
    live = [0, 1]  # uA has no Q-function
    # the shaped optimum is the unshaped one minus Phi(u): the same argmax everywhere
    torch.testing.assert_close(shaped[:, live], plain[:, live] - phi[live][None, :, None])
    assert torch.equal(shaped[:, live].argmax(-1), plain[:, live].argmax(-1))
    assert plain[3, 0].argmax() == 0  # from the start in u0: left, towards 'a'


def test_the_potentials_are_recomputed_when_an_agent_relearns():
    cfg = Config.make(shaping=True, gamma=0.9).learner
    rms = [TensorRM(RewardMachine.trivial(RM.propositions)), TensorRM(RM)]
    q = TeamDeepQ(cfg, 7, 7, rms, torch.device("cpu"))
    assert q.rm.potential[0].tolist() == [0.0, 0.0, 0.0]
    q.reset(0, TensorRM(RM))
    torch.testing.assert_close(q.rm.potential[0], torch.tensor([0.9, 1.0, 0.0]))
    torch.testing.assert_close(q.loss.rm.potential[1], torch.tensor([0.9, 1.0, 0.0]))
    cfg = Config.make(shaping=True, shaping_potential="progress", gamma=0.9).learner
    progress = TeamDeepQ(cfg, 7, 7, rms, torch.device("cpu"))
    progress.reset(0, TensorRM(RM))
    assert progress.loss.rm.potential[0].tolist() == [-2.0, -1.0, 0.0]
