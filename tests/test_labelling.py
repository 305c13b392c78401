"""The two labelling functions: ``physical`` fast paths equal the reference dynamics, and
hand-written scenarios where the labellings differ (RMs and plumbing: test_labelling_rms)."""

import dataclasses
import functools
import operator

import pytest
import torch

from deeprm.envs.collect import SubgoalPolicy
from deeprm.envs.compiled import CompiledIsolated, FastTeam
from deeprm.envs.dynamics import LABELLINGS, make_dynamics
from deeprm.envs.grid import DOWN, LEFT, NONE, RIGHT, UP
from deeprm.envs.named import get_map
from tests.test_dynamics import events_at, run_script


def _names(dyn, label: torch.Tensor) -> list[str]:
    return [p for k, p in enumerate(dyn.propositions) if int(label) >> k & 1]


def _seen(label: torch.Tensor) -> int:
    """The OR of a batch of label bitmasks."""
    return functools.reduce(operator.or_, label.unique().tolist(), 0)


# -- 1. the compiled fast paths equal the reference dynamics -----------------------------------
@pytest.mark.parametrize("name, agent", [("three-buttons", 0), ("three-buttons", 1),
                                         ("three-buttons", 2), ("rendezvous", 0),
                                         ("rendezvous", 1), ("three-buttons-15", 2)])
def test_compiled_isolated_equals_reference_physical(name, agent):
    ref = make_dynamics(get_map(name), agent, labelling="physical")
    comp = CompiledIsolated(ref)
    gen = torch.Generator().manual_seed(agent)
    b = 2048
    cells, flags = ref.initial(b)
    s = comp.initial(b)
    seen = 0
    for _ in range(200):
        a = torch.randint(0, 5, (b, 1), generator=gen)
        u = torch.rand(b, 2, generator=gen)
        out = ref.step(cells, flags, a, u[:, :1], u[:, 1])
        s, label, done = comp.step(s, a[:, 0], u[:, 0], u[:, 1])
        c2, f2 = comp.decode(s)
        assert torch.equal(out.cells, c2) and torch.equal(out.flags, f2)
        assert torch.equal(out.label, label) and torch.equal(out.done, done)
        cells, flags = out.cells, out.flags
        seen |= _seen(label)
    assert seen == (1 << len(ref.propositions)) - 1, "some proposition never fired"


@pytest.mark.parametrize("name, compiled, gathered", [
    ("three-buttons", True, True), ("rendezvous", True, True), ("rendezvous-3", True, True),
    ("three-buttons-15", True, True), ("rendezvous-5", False, True),
    ("three-buttons", True, False), ("three-buttons-15", True, False)])
def test_fast_team_equals_reference_physical(name, compiled, gathered):
    """``gathered=False``: the door offsets computed per step, the path FastTeam takes where
    its per-flag-pattern offset table would be too large (no such map has doors)."""
    m = get_map(name)
    ref = make_dynamics(m, labelling="physical")
    fast = FastTeam(make_dynamics(m, labelling="physical"))
    assert fast._events_compiled == compiled  # rendezvous-5: 2**16 flag patterns x 3**5 cells
    assert fast._offsets is not None
    if not gathered:
        fast._offsets = None
    pol = SubgoalPolicy(m, epsilon=0.5, seed=0)
    gen = torch.Generator().manual_seed(0)
    b, n = 1024, ref.n_movers
    c1, f1 = ref.initial(b)
    c2, f2 = fast.initial(b)
    seen, done = 0, torch.zeros(b, dtype=torch.bool)
    for _ in range(150):
        a = pol(c1, f1)
        u = torch.rand(b, n + 1, generator=gen) ** 0.2  # push mass towards slips
        o1 = ref.step(c1, f1, a, u[:, :-1], u[:, -1])
        o2 = fast.step(c2, f2, a, u[:, :-1], u[:, -1])
        for x, y in zip(o1, o2, strict=True):
            assert torch.equal(x, y)
        c1, f1, c2, f2 = o1.cells, o1.flags, o2.cells, o2.flags
        seen |= _seen(o1.label)
        done |= o1.done
    assert seen == (1 << len(ref.propositions)) - 1, "some proposition never fired"
    assert done.any()


@pytest.mark.parametrize("name", ["three-buttons", "rendezvous-3"])
@pytest.mark.parametrize("labelling", LABELLINGS)
def test_team_events_depend_only_on_special_cells(name, labelling):
    """On any flags, moving an agent between two cells outside its ``special_cells`` changes
    nothing (what FastTeam's event compilation relies on)."""
    dyn = make_dynamics(get_map(name), labelling=labelling)
    gen = torch.Generator().manual_seed(0)
    b, n, hw = 8192, dyn.n_movers, dyn.grid.height * dyn.grid.width
    flags = torch.rand(b, len(dyn.flag_names), generator=gen) < 0.5
    cells = torch.randint(0, hw, (b, n), generator=gen)
    other = torch.randint(0, hw, (b, n), generator=gen)
    special = torch.zeros(n, hw, dtype=torch.bool)
    for i in range(n):
        special[i, list(dyn.special_cells(i))] = True
    agents = torch.arange(n)
    swap = ~special[agents, cells] & ~special[agents, other]
    moved = torch.where(swap, other, cells)
    assert swap.any() and (~swap).any()
    a, m = dyn.events(flags, cells), dyn.events(flags, moved)
    assert torch.equal(a.flags, m.flags) and torch.equal(a.label, m.label)
    assert torch.equal(a.done, m.done)


# -- 2. hand-written scenarios -------------------------------------------------------------------
def _flags(dyn, *on: str) -> torch.Tensor:
    """``[1, F]`` flags with the named ones set."""
    assert set(on) <= set(dyn.flag_names)
    return torch.tensor([[f in on for f in dyn.flag_names]])


def _walk(dyn, start, flags, moves, coin=1.0):
    """Run ``moves`` (one row per step) from cells ``start`` without slips; the
    labels' proposition names and done per step. ``coin`` is the teammates' uniform."""
    cells = torch.tensor([[dyn.grid.cell(c) for c in start]])
    labels, dones = [], []
    for row in moves:
        out = dyn.step(cells, flags, torch.tensor([row]), torch.zeros(1, len(row)),
                       torch.full((1,), coin))
        cells, flags = out.cells, out.flags
        labels.append(_names(dyn, out.label))
        dones.append(bool(out.done))
    return labels, dones


def _both(m, agent, **kw):
    return {lab: make_dynamics(m, agent, slip=0.0, labelling=lab, **kw) for lab in LABELLINGS}


def test_rendezvous_isolated_goal_before_the_rendezvous(rendezvous2):
    for lab, dyn in _both(rendezvous2, 0).items():  # A1's goal is (9, 7)
        labels, dones = _walk(dyn, [(9, 6)], _flags(dyn), [[RIGHT], [LEFT], [RIGHT]])
        want = [["g1"], [], ["g1"]] if lab == "physical" else [[], [], []]
        assert labels == want and dones == [False] * 3, lab


def test_rendezvous_isolated_w_arrivals_and_leaves(rendezvous2):
    moves = [[RIGHT], [NONE], [LEFT], [RIGHT], [LEFT]]  # W = (3, 4): on, stay (r), off, on, off
    want = {"gated": [["r1"], ["r"], [], [], []],
            "physical": [["r1"], ["r"], ["l1"], ["r1"], ["l1"]]}
    for lab, dyn in _both(rendezvous2, 0, sync_prob=1.0).items():
        labels, dones = _walk(dyn, [(3, 3)], _flags(dyn), moves, coin=0.0)
        assert labels == want[lab] and not any(dones), lab
    # after the rendezvous, arriving on the goal completes the sub-task in both modes
    for lab, dyn in _both(rendezvous2, 0).items():
        labels, dones = _walk(dyn, [(9, 6)], _flags(dyn, "rendezvous"), [[RIGHT], [LEFT]])
        assert labels == [["g1"], []] and dones == [True, False], lab


def test_three_buttons_a2_on_red_before_green(three_buttons):
    moves = [[RIGHT], [NONE], [LEFT]]  # onto red (6, 9), stay, off
    want = {"gated": [[], [], []], "physical": [["a2br"], [], ["a2lr"]]}
    for lab, dyn in _both(three_buttons, 1, sync_prob=1.0).items():
        labels, dones = _walk(dyn, [(6, 8)], _flags(dyn, "yellow"), moves, coin=0.0)
        assert labels == want[lab] and not any(dones), lab
    # with green pressed, staying on red lets the simulated A3 press it: br, done
    for lab, dyn in _both(three_buttons, 1, sync_prob=1.0).items():
        labels, dones = _walk(dyn, [(6, 8)], _flags(dyn, "yellow", "green"), moves[:2],
                              coin=0.0)
        assert labels == [["a2br"], ["br"]] and dones == [False, True], lab


def test_three_buttons_a1_on_yellow_twice(three_buttons):
    moves = [[RIGHT], [RIGHT], [LEFT], [RIGHT]]  # (0,0) -> (0,2) yellow, off, on again
    want = {"gated": [[], ["by"], [], []], "physical": [[], ["by"], [], ["by"]]}
    for lab, dyn in _both(three_buttons, 0, sync_prob=0.0).items():
        labels, _ = _walk(dyn, [(0, 0)], dyn.initial(1)[1], moves)
        assert labels == want[lab], lab


def test_three_buttons_team_red_fires_once_then_leaves(three_buttons):
    moves = [[NONE, RIGHT, DOWN], [NONE] * 3, [NONE] * 3, [NONE, LEFT, UP]]
    want = {"gated": [["a2br", "a3br"], ["br"], [], []],
            "physical": [["a2br", "a3br"], ["br"], [], ["a2lr", "a3lr"]]}
    for lab, dyn in _both(three_buttons, None).items():  # A2, A3 next to red (6, 9)
        flags = _flags(dyn, "yellow", "green")
        labels, _ = _walk(dyn, [(0, 0), (6, 8), (5, 9)], flags, moves)
        assert labels == want[lab], lab


def test_rendezvous_team_goal_before_rendezvous(rendezvous2):
    for lab, dyn in _both(rendezvous2, None).items():
        flags = _flags(dyn)
        cells = torch.tensor([[dyn.grid.cell((9, 6)), dyn.grid.cell((0, 3))]])
        out = dyn.step(cells, flags, torch.tensor([[RIGHT, NONE]]), torch.zeros(1, 2),
                       torch.ones(1))
        assert _names(dyn, out.label) == (["g1"] if lab == "physical" else [])
        # the arrival does not count: A1's goal comes after the rendezvous
        reached = "a1_reached" if lab == "physical" else "a1_at_goal"
        assert not out.flags[0, dyn.flag_names.index(reached)] and not out.done
    dyn = make_dynamics(rendezvous2, slip=0.0, labelling="physical")
    flags = _flags(dyn, "rendezvous", "a2_reached", "a2_on_goal")
    labels, dones = _walk(dyn, [(9, 6), (7, 9)], flags, [[RIGHT, NONE]])
    assert labels == [["g1"]] and dones == [True]


def test_three_buttons_a1_on_goal_before_red(three_buttons):
    """Placed behind the closed red door, A1 arrives on G: physical ``g``, but not done."""
    for lab, dyn in _both(three_buttons, None).items():
        labels, dones = _walk(dyn, [(9, 9), (0, 5), (0, 8)], _flags(dyn, "yellow", "green"),
                              [[UP, NONE, NONE]])
        assert labels == ([["g"]] if lab == "physical" else [[]]) and dones == [False], lab
    for lab, dyn in _both(three_buttons, 0).items():
        labels, dones = _walk(dyn, [(9, 9)], _flags(dyn, "yellow"), [[UP]])
        assert labels == ([["g"]] if lab == "physical" else [[]]) and dones == [False], lab


def test_physical_starts_on_an_event_cell(three_buttons, rendezvous2):
    """Occupancy flags start from the start cells: no arrival where an agent already is."""
    yellow = three_buttons.buttons["yellow"]
    m = dataclasses.replace(three_buttons, starts=(yellow, *three_buttons.starts[1:]))
    for agent in (None, 0):
        dyn = make_dynamics(m, agent, slip=0.0, sync_prob=0.0, labelling="physical")
        _, flags = dyn.initial(1)
        on = "a1_on_yellow" if agent is None else "on_yellow"
        assert flags[0].tolist() == [f == on for f in dyn.flag_names]
        labels, _ = _walk(dyn, [yellow] + list(m.starts[1:] if agent is None else []), flags,
                          [[NONE] * dyn.n_movers, [LEFT] + [NONE] * (dyn.n_movers - 1),
                           [RIGHT] + [NONE] * (dyn.n_movers - 1)])
        assert labels == [[], [], ["by"]]
    w = rendezvous2.rendezvous
    m = dataclasses.replace(rendezvous2, starts=(w, rendezvous2.starts[1]))
    dyn = make_dynamics(m, 0, slip=0.0, sync_prob=1.0, labelling="physical")
    cells, flags = dyn.initial(1)
    assert flags.tolist() == [[True, False, False]]
    labels, _ = _walk(dyn, [w], flags, [[NONE], [LEFT]], coin=0.0)
    assert labels == [["r"], ["l1"]]
    team = make_dynamics(m, slip=0.0, labelling="physical")
    _, flags = team.initial(2)
    assert flags[:, team.flag_names.index("a1_on_w")].all()
    assert not flags[:, team.flag_names.index("a2_on_w")].any()
    labels, _ = _walk(team, [w, rendezvous2.starts[1]], flags[:1], [[LEFT, NONE]])
    assert labels == [["l1"]]


def test_scripted_team_runs_physical(three_buttons, rendezvous2):
    from deeprm.envs.play import SCRIPTS as EXAMPLES

    trace, _, done_at = run_script(three_buttons, EXAMPLES / "three-buttons-17.actions",
                                   labelling="physical")
    assert events_at(trace) == {2: ["by"], 6: ["bg"], 10: ["a2br"], 11: ["a3br"], 12: ["br"],
                                17: ["g"]} and done_at == 17
    # both agents leave W on the very step r fires: physical labels hold l1, l2 and r at once
    trace, _, done_at = run_script(rendezvous2, EXAMPLES / "rendezvous-16.actions",
                                   labelling="physical")
    assert events_at(trace) == {4: ["r2"], 7: ["r1"], 8: ["l1", "l2", "r"], 16: ["g1", "g2"]}
    assert done_at == 16
