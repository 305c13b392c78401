"""The exact oracle: the spec's optima, and the structured oracle equals joint BFS."""

import dataclasses
import random

import pytest

from deeprm.envs.generate import rendezvous_map, three_buttons_map
from deeprm.envs.named import get_map
from deeprm.envs.oracle import Unsolvable, joint_bfs, optimal_steps, structured, unreachable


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


@pytest.mark.parametrize("seed", range(6))
def test_unreachable_says_why_exactly_when_structured_finds_no_way(seed):
    # random walls on small generated maps: some solvable, some not
    rng = random.Random(seed)
    verdicts = set()
    for m in (three_buttons_map(7, seed), rendezvous_map(7, 3, seed)):
        keep = {*m.starts, *m.goals, *m.buttons.values(), m.goal, m.rendezvous,
                *(t for tiles in m.doors.values() for t in tiles)}
        free = [(r, c) for r in range(m.height) for c in range(m.width)
                if (r, c) not in m.walls and (r, c) not in keep]
        for k in range(12):
            walled = dataclasses.replace(m, walls=m.walls | frozenset(rng.sample(free, k)))
            why = unreachable(walled)
            try:
                structured(walled)
                solvable = True
            except Unsolvable:
                solvable = False
            assert (why is None) == solvable, (walled, why)
            verdicts.add(solvable)
            if why is not None:
                assert why[1] not in walled.walls and "cannot reach" in why[0]
    assert verdicts == {True, False} or seed > 2  # the first seeds meet both
