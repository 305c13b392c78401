"""Trace collection (deeprm.envs.collect) and synthetic RMs (deeprm.induction.synthetic)."""

import pytest
import torch

from deeprm.envs.collect import (
    SubgoalPolicy,
    collect_isolated,
    collect_team,
    distances,
    next_actions,
)
from deeprm.envs.grid import DOWN, NONE, RIGHT, GridTensors
from deeprm.envs.named import get_map
from deeprm.envs.team_env import TeamGridEnv
from deeprm.induction.synthetic import is_minimal, random_rm, rm_walk_traces
from deeprm.induction.traces import TraceSet, misfits
from deeprm.rm import from_event_transitions, is_event_rm, task_rms
from deeprm.tasks import local_propositions, team_propositions


def _same(a, b) -> bool:
    return a.goal == b.goal and a.incomplete == b.incomplete


def _consistent(rm, ts, max_steps: int, sequential: bool = False) -> bool:
    """Goal traces end in uA and pass it nowhere before (so their prefixes, the incomplete
    traces TraceSet adds, are rejected); timeouts (``max_steps`` labels) are rejected. One
    traversal per trace, where calling ``accepts`` on every prefix would be quadratic."""
    for t in ts.goal:
        states = rm.traverse(t, sequential)
        if states[-1] != rm.uA or rm.uA in states[:-1]:
            return False
    timeouts = [t for t in ts.incomplete if len(t) == max_steps]
    return not any(rm.accepts(t, sequential) for t in timeouts)


# -- isolated envs ---------------------------------------------------------------------------
@pytest.mark.parametrize("task, n, agent", [("three-buttons", 3, 1), ("rendezvous", 2, 0)])
def test_isolated_traces_match_the_local_rm(task, n, agent):
    m = get_map("three-buttons" if task == "three-buttons" else "rendezvous")
    ts = collect_isolated(m, agent, 200, seed=0)
    truth = task_rms(task, n)[1][agent]
    assert ts.propositions == local_propositions(task, n, agent)
    assert len(ts.goal) > 0 and len(ts.incomplete) > 0
    assert _consistent(truth, ts, 1000)
    assert not _consistent(task_rms(task, n)[1][1 - agent], ts, 1000)  # the check can fail
    assert any(not label for t in ts.goal for label in t)  # empty labels are kept


def test_isolated_step_limit_makes_incomplete_traces(three_buttons):
    ts = collect_isolated(three_buttons, 1, 20, batch=8, max_steps=6, seed=3)
    assert not ts.goal  # A2 needs far more than 6 steps
    assert max(len(t) for t in ts.incomplete) == 6
    assert all(len(t) == 6 for t in ts.incomplete)  # no prefixes: no goal traces


def test_isolated_uses_the_given_policy(three_buttons):
    def stay(td):
        return torch.full(td["state"].shape, NONE)

    ts = collect_isolated(three_buttons, 1, 10, batch=4, max_steps=50, seed=0, policy=stay)
    assert not ts.goal
    seen = {p for t in ts.incomplete for label in t for p in label}
    assert seen == {"by"}  # only the simulated teammate moves; A2 never reaches green


def test_isolated_is_deterministic_given_the_seed(rendezvous2):
    a = collect_isolated(rendezvous2, 1, 40, batch=16, max_steps=300, seed=5)
    b = collect_isolated(rendezvous2, 1, 40, batch=16, max_steps=300, seed=5)
    c = collect_isolated(rendezvous2, 1, 40, batch=16, max_steps=300, seed=6)
    assert _same(a, b)
    assert not _same(a, c)


@pytest.mark.parametrize("episodes, batch", [(7, 64), (70, 16), (0, 8)])
def test_exactly_the_requested_episodes_are_recorded(three_buttons, monkeypatch,
                                                     episodes, batch):
    added = []
    for outcome in ("goal", "incomplete"):
        original = getattr(TraceSet, f"add_{outcome}")
        monkeypatch.setattr(TraceSet, f"add_{outcome}",
                            lambda self, t, o=original, k=outcome: added.append(k) or o(self, t))
    collect_isolated(three_buttons, 2, episodes, batch=batch, max_steps=40, seed=1)
    assert len(added) == episodes


# -- team envs -------------------------------------------------------------------------------
def test_team_traces_three_buttons(three_buttons):
    ts = collect_team(three_buttons, 50, seed=0)
    truth = task_rms("three-buttons", 3)[0]
    assert ts.propositions == team_propositions("three-buttons", 3)
    assert len(ts.goal) >= 40
    assert all(truth.accepts(t, sequential=True) for t in ts.goal)
    assert not any(truth.accepts(t, sequential=True) for t in ts.incomplete)
    events = {p for t in ts.goal for label in t for p in label}
    assert events & {"a2lr", "a3lr"}


def test_team_traces_rendezvous(rendezvous2):
    ts = collect_team(rendezvous2, 50, seed=0)
    truth = task_rms("rendezvous", 2)[0]
    assert len(ts.goal) >= 40
    assert all(truth.accepts(t, sequential=True) for t in ts.goal)
    assert not any(truth.accepts(t, sequential=True) for t in ts.incomplete)
    assert {p for t in ts.goal for label in t for p in label} & {"l1", "l2"}


def test_team_is_deterministic_given_the_seed(three_buttons):
    a, b = collect_team(three_buttons, 30, seed=2), collect_team(three_buttons, 30, seed=2)
    assert _same(a, b)
    assert not _same(a, collect_team(three_buttons, 30, seed=3))


@pytest.mark.parametrize("name, optimum, extra", [("three-buttons", 17, 0), ("rendezvous", 16, 1)])
def test_greedy_policy_without_slip_is_near_optimal(name, optimum, extra):
    """epsilon = 0, no slip: ThreeButtons in the optimal 17 steps; Rendezvous one step over
    the optimum (the agents wait on W for ``r`` instead of leaving on the step it fires).
    The optima are the oracle's (tests/test_oracle.py)."""
    torch.set_num_threads(1)  # single-env steps: threads only add wake-ups
    m = get_map(name)
    env = TeamGridEnv(m, batch_size=1, slip=0.0, seed=0)
    pol = SubgoalPolicy(m, epsilon=0.0)
    td, steps = env.reset(), 0
    while not td["terminated"].item() and steps < 100:
        td["agents", "action"] = pol(td["cells"], td["flags"])
        td = env.step(td)["next"]
        steps += 1
    assert steps == optimum + extra


def test_policy_rejects_bad_epsilon(three_buttons):
    with pytest.raises(ValueError, match="epsilon"):
        SubgoalPolicy(three_buttons, epsilon=1.5)


def test_bfs_tables_on_an_open_grid_and_behind_a_door(three_buttons, rendezvous2):
    g = GridTensors.build(rendezvous2)  # 10x10, no walls
    target = g.cell((3, 4))
    d = distances(g.move, target)
    assert torch.equal(d, (g.rows - 3).abs() + (g.cols - 4).abs())
    nxt = next_actions(g.move, target)
    assert nxt[target] == NONE and nxt[g.cell((0, 4))] == DOWN and nxt[g.cell((3, 0))] == RIGHT
    assert torch.all(d[g.move[torch.arange(100), nxt]] == (d - 1).clamp(min=0))
    # A2 behind the closed yellow door cannot reach green: unreachable, action none
    tb = GridTensors.build(three_buttons)
    door = tb.cell_mask(three_buttons.doors["yellow"])
    green = tb.cell(three_buttons.buttons["green"])
    start = tb.cell(three_buttons.starts[1])
    assert distances(tb.move, green)[start] < 100
    assert distances(tb.move, green, blocked=door)[start] >= 1 << 30
    assert next_actions(tb.move, green, blocked=door)[start] == NONE


# -- synthetic RMs ---------------------------------------------------------------------------
@pytest.mark.parametrize("n, k, seed", [(2, 3, 0), (4, 6, 1), (8, 8, 2), (12, 10, 3)])
def test_random_rm_properties(n, k, seed):
    rm = random_rm(n, k, seed)
    assert rm.states == tuple(f"u{i}" for i in range(n - 1)) + ("uA",)
    assert rm.propositions == tuple(f"p{i}" for i in range(k))
    assert is_event_rm(rm) and is_minimal(rm)
    succ = {u: {e.dst for e in rm.outgoing(u)} for u in rm.states}
    for u in rm.states[:-1]:
        assert 1 <= len(rm.outgoing(u)) <= 3
        assert len(succ[u]) == len(rm.outgoing(u))  # one edge per (src, dst) pair
    reach, todo = {rm.u0}, [rm.u0]
    while todo:
        for v in succ[todo.pop()] - reach:
            reach.add(v)
            todo.append(v)
    assert reach == set(rm.states)
    for u in rm.states:
        seen, todo = {u}, [u]
        while todo:
            for v in succ[todo.pop()] - seen:
                seen.add(v)
                todo.append(v)
        assert rm.uA in seen
    assert random_rm(n, k, seed) == rm


def test_random_rms_differ_by_seed_and_reject_bad_sizes():
    assert len({random_rm(8, 8, s) for s in range(5)}) == 5
    with pytest.raises(ValueError):
        random_rm(1, 4, 0)


@pytest.mark.parametrize("u2_event, minimal", [("p0", False), ("p1", True)])
def test_is_minimal_detects_equivalent_states(u2_event, minimal):
    # u1 goes to uA on p0; u2 on u2_event: the same event makes u1 and u2 equivalent
    rm = from_event_transitions(("p0", "p1", "p2"), ("u0", "u1", "u2", "uA"), "u0", "uA",
                                [("u0", "p1", "u1"), ("u0", "p2", "u2"), ("u1", "p0", "uA"),
                                 ("u2", u2_event, "uA")])
    assert is_minimal(rm) is minimal


def test_rm_walk_traces_are_consistent_with_the_rm():
    rm = random_rm(8, 8, 3)
    ts = rm_walk_traces(rm, 300, length=(5, 30), seed=1)
    assert ts.propositions == rm.propositions
    assert misfits(rm, ts) == ([], [])
    assert all(len(t) <= 30 for t in ts.goal | ts.incomplete)
    longest_incomplete = {t for t in ts.incomplete if not any(t == g[: len(t)] for g in ts.goal)}
    assert all(len(t) >= 5 for t in longest_incomplete)
    assert 0.1 * 300 < len(ts.goal) < 0.9 * 300
    assert all(len(label) <= 1 for t in ts.goal for label in t)
    assert _same(ts, rm_walk_traces(rm, 300, length=(5, 30), seed=1))
    assert not _same(ts, rm_walk_traces(rm, 300, length=(5, 30), seed=2))


def test_rm_walk_goal_bias_steers_to_the_goal():
    rm = random_rm(10, 10, 4)
    low = rm_walk_traces(rm, 300, p_goal_bias=0.0, seed=0)
    high = rm_walk_traces(rm, 300, p_goal_bias=0.5, seed=0)
    assert len(high.goal) > len(low.goal) + 30
    with pytest.raises(ValueError, match="length"):
        rm_walk_traces(rm, 3, length=(0, 4))


def test_collection_restores_the_thread_count(three_buttons):
    torch.set_num_threads(2)
    collect_team(three_buttons, 2, seed=0)
    assert torch.get_num_threads() == 2
