"""The exact oracle: the spec's optima, and the structured oracle equals joint BFS."""

import pytest

from deeprm.envs.generate import rendezvous_map, three_buttons_map
from deeprm.envs.named import get_map
from deeprm.envs.oracle import joint_bfs, optimal_steps, structured


@pytest.mark.parametrize("name, steps", [("three-buttons", 17), ("rendezvous", 16),
                                         ("rendezvous-10", 21)])
def test_spec_optima(name, steps):
    assert optimal_steps(get_map(name), "structured") == steps


def test_joint_bfs_matches_spec_on_paper_maps():
    assert joint_bfs(get_map("three-buttons")) == 17
    assert joint_bfs(get_map("rendezvous")) == 16


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_structured_equals_joint_bfs_on_generated_maps(seed):
    tb = three_buttons_map(7, seed)
    assert structured(tb) == joint_bfs(tb)
    rv = rendezvous_map(7, 2, seed, walls=0.15)
    assert structured(rv) == joint_bfs(rv)


@pytest.mark.slow
def test_structured_equals_joint_bfs_three_agents():
    rv = rendezvous_map(7, 3, 0, walls=0.15)
    assert structured(rv) == joint_bfs(rv)


def test_structured_scales_to_large_maps():
    assert structured(three_buttons_map(50, 0)) > 50
    assert structured(rendezvous_map(50, 10, 0)) > 25
