"""Generated maps: solvable, topology of the original, deterministic, reachable by name."""

from __future__ import annotations

import dataclasses

import pytest

from deeprm.envs.generate import (
    MAX_GEN_SIZE,
    MIN_GEN_SIZE,
    check_solvable,
    generated_map,
    generated_name,
    reachable,
    rendezvous_map,
    three_buttons_map,
)
from deeprm.envs.layout import GridMap
from deeprm.envs.mapfile import MapError, format_map, parse_map
from deeprm.envs.named import get_map

SIZES = (7, 10, 25, 50)


def assert_three_buttons_topology(m: GridMap) -> None:
    """Each door is needed by the agent it blocks, and A1 is confined to its side."""
    doors, buttons = m.doors, m.buttons
    a1, a2, a3 = m.starts
    assert buttons["green"] not in reachable(m, a2, doors["yellow"])
    assert buttons["red"] not in reachable(m, a3, doors["green"])
    assert m.goal not in reachable(m, a1, doors["red"])
    assert buttons["green"] not in reachable(m, a1)  # A1 never enters the other rooms
    assert m.goal not in reachable(m, a2) and m.goal not in reachable(m, a3)
    assert 1 <= len({c for _, c in doors["red"]}) <= 3  # door thickness
    for colour in ("yellow", "green"):
        assert 1 <= len({r for r, _ in doors[colour]}) <= 3


@pytest.mark.parametrize("size", SIZES)
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_three_buttons_generated(size: int, seed: int) -> None:
    m = three_buttons_map(size, seed)
    assert (m.task, m.height, m.width, m.n_agents) == ("three-buttons", size, size, 3)
    check_solvable(m)
    assert_three_buttons_topology(m)
    assert parse_map(format_map(m)) == m
    assert get_map(m.name) == m


def test_three_buttons_every_size() -> None:
    for size in range(MIN_GEN_SIZE, MAX_GEN_SIZE + 1):
        m = three_buttons_map(size, seed=size)
        assert_three_buttons_topology(m)  # check_solvable already ran inside the generator


@pytest.mark.parametrize("size", SIZES)
@pytest.mark.parametrize("n", [2, 4, 10])
def test_rendezvous_generated(size: int, n: int) -> None:
    m = rendezvous_map(size, n, seed=3)
    assert (m.task, m.height, m.width, m.n_agents, len(m.goals)) == ("rendezvous", size, size, n, n)
    check_solvable(m)
    assert len({*m.starts, *m.goals, m.rendezvous}) == 2 * n + 1
    assert all(abs(x - size // 2) <= max(1, size // 10) for x in m.rendezvous)
    assert m.walls == frozenset()
    assert parse_map(format_map(m)) == m
    assert get_map(m.name) == m


@pytest.mark.parametrize(("size", "n", "density"), [(10, 4, 0.2), (25, 10, 0.3), (12, 20, 0.4)])
def test_rendezvous_walls_keep_the_grid_connected(size: int, n: int, density: float) -> None:
    m = rendezvous_map(size, n, seed=1, walls=density)
    check_solvable(m)
    features = {*m.starts, *m.goals, m.rendezvous}
    assert not features & m.walls
    assert len(m.walls) >= 0.5 * min(density * size * size, size * size - len(features))
    assert len(reachable(m, m.rendezvous)) == size * size - len(m.walls)
    assert get_map(m.name) == m and m.name.endswith(f"-w{round(density * 100)}")


def test_starts_and_goals_are_spread_out() -> None:
    m = rendezvous_map(25, 4, seed=0)
    points = [*m.starts, *m.goals, m.rendezvous]
    closest = min(
        abs(p[0] - q[0]) + abs(p[1] - q[1]) for i, p in enumerate(points) for q in points[:i]
    )
    assert closest >= 5


def test_deterministic_and_seed_dependent() -> None:
    assert three_buttons_map(25, 4) == three_buttons_map(25, 4)
    assert rendezvous_map(25, 4, 4, walls=0.1) == rendezvous_map(25, 4, 4, walls=0.1)
    layouts = {format_map(three_buttons_map(25, s)).split("\n", 1)[1] for s in range(5)}
    assert len(layouts) == 5
    rv = {format_map(rendezvous_map(25, 4, s)).split("\n", 1)[1] for s in range(5)}
    assert len(rv) == 5


def test_names() -> None:
    assert get_map("three-buttons-25") == three_buttons_map(25, 0)
    assert get_map("rendezvous-25x4") == rendezvous_map(25, 4, 0)
    assert get_map("three-buttons-9-s2") == three_buttons_map(9, 2)
    assert get_map("rendezvous-12x3-s5-w20") == rendezvous_map(12, 3, 5, walls=0.2)
    assert generated_name("rendezvous", 12, 3, seed=5, walls=0.2) == "rendezvous-12x3-s5-w20"
    assert generated_name("three-buttons", 25) == "three-buttons-25"
    assert generated_map("three-buttons") is None and generated_map("rendezvous-3") is None
    with pytest.raises(ValueError, match="7..50 cells wide, got 6"):
        get_map("three-buttons-6")
    with pytest.raises(ValueError, match="1..20 agents, got 21"):
        get_map("rendezvous-10x21")


@pytest.mark.parametrize(
    "call",
    [
        lambda: three_buttons_map(6, 0),
        lambda: three_buttons_map(51, 0),
        lambda: three_buttons_map(10, -1),
        lambda: rendezvous_map(10, 0, 0),
        lambda: rendezvous_map(10, 21, 0),
        lambda: rendezvous_map(10, 2, 0, walls=0.5),
    ],
)
def test_bad_generator_arguments(call) -> None:
    with pytest.raises(ValueError):
        call()


def test_check_solvable_rejects_broken_maps() -> None:
    tb = get_map("three-buttons")
    check_solvable(tb)
    walled = dataclasses.replace(tb, walls=tb.walls | {(0, 1), (1, 2)})  # around yellow (0,2)
    with pytest.raises(MapError, match=r"A1 cannot reach the yellow button \(0, 2\).*red door"):
        check_solvable(walled)
    behind_red = {**tb.buttons, "yellow": (9, 9)}  # reachable only through A1's own door
    with pytest.raises(MapError, match=r"A1 cannot reach the yellow button \(9, 9\).*red door"):
        check_solvable(dataclasses.replace(tb, buttons=behind_red))
    with pytest.raises(MapError, match="A2 cannot reach the green button"):
        check_solvable(dataclasses.replace(tb, walls=tb.walls | {(4, 4), (4, 5), (4, 6)}))
    with pytest.raises(MapError, match="A3 cannot reach the red button"):
        check_solvable(dataclasses.replace(tb, walls=tb.walls | {(4, 8), (4, 9)}))
    with pytest.raises(MapError, match="A1 cannot reach the goal G"):
        check_solvable(dataclasses.replace(tb, walls=tb.walls | {(8, 4), (9, 4)}))
    with pytest.raises(MapError, match="A2 cannot reach the red button"):
        check_solvable(dataclasses.replace(tb, walls=tb.walls | {(5, 7), (6, 7)}))
    with pytest.raises(MapError, match="must be distinct"):
        check_solvable(dataclasses.replace(tb, starts=((0, 0), (0, 5), (0, 5))))
    with pytest.raises(MapError, match="on a door tile"):
        check_solvable(dataclasses.replace(tb, starts=((0, 0), (2, 4), (0, 8))))
    rv = get_map("rendezvous")
    check_solvable(rv)
    boxed = dataclasses.replace(rv, walls=frozenset({(2, 4), (4, 4), (3, 3), (3, 5)}))
    with pytest.raises(MapError, match=r"start of A1 \(0, 0\) and W \(3, 4\) are not connected"):
        check_solvable(boxed)
    with pytest.raises(MapError, match="goals must be distinct"):
        check_solvable(dataclasses.replace(rv, goals=((9, 7), (9, 7))))
    with pytest.raises(MapError, match="one goal per agent"):
        check_solvable(dataclasses.replace(rv, goals=((9, 7),)))
