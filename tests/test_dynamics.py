"""The pure batched dynamics: the spec's scripted runs, blocking, slip, isolated coins."""

import pytest
import torch

from deeprm.envs.dynamics import make_dynamics
from deeprm.envs.grid import DOWN, LEFT, NONE, RIGHT, UP, GridTensors, slip_actions
from deeprm.envs.play import SCRIPTS as EXAMPLES
from deeprm.envs.play import load_actions


def run_script(m, path, slip=0.0, labelling="gated"):
    dyn = make_dynamics(m, slip=slip, labelling=labelling)
    cells, flags = dyn.initial(1)
    trace, positions, done_at = [], [], None
    for t, row in enumerate(load_actions(path, m.n_agents), start=1):
        out = dyn.step(cells, flags, torch.tensor([row]), torch.zeros(1, len(row)),
                       torch.ones(1))
        cells, flags = out.cells, out.flags
        trace.append({p for k, p in enumerate(dyn.propositions) if int(out.label) >> k & 1})
        positions.append(dyn.grid.positions(cells)[0].tolist())
        if bool(out.done) and done_at is None:
            done_at = t
    return trace, positions, done_at


def events_at(trace):
    return {t: sorted(lab) for t, lab in enumerate(trace, start=1) if lab}


def test_three_buttons_scripted_trace(three_buttons):
    trace, positions, done_at = run_script(three_buttons, EXAMPLES / "three-buttons-17.actions")
    assert events_at(trace) == {2: ["by"], 6: ["bg"], 10: ["a2br"], 11: ["a3br"], 12: ["br"],
                                17: ["g"]}
    assert positions[1] == [[0, 2], [1, 6], [1, 9]]
    assert done_at == 17


def test_rendezvous_scripted_trace(rendezvous2):
    trace, _, done_at = run_script(rendezvous2, EXAMPLES / "rendezvous-16.actions")
    assert events_at(trace) == {4: ["r2"], 7: ["r1"], 8: ["r"], 16: ["g1", "g2"]}
    assert done_at == 16


def _step_team(dyn, cells, flags, actions):
    out = dyn.step(cells, flags, torch.tensor([actions]), torch.zeros(1, 3), torch.ones(1))
    return out.cells, out.flags, dyn.grid.positions(out.cells)[0].tolist()


def test_walls_borders_and_closed_doors_block(three_buttons):
    dyn = make_dynamics(three_buttons, slip=0.0)
    cells, flags = dyn.initial(1)
    # A1 up off the grid stays; A2 right then down, down: (1,6) then the closed yellow door.
    cells, flags, pos = _step_team(dyn, cells, flags, [UP, RIGHT, NONE])
    assert pos[0] == [0, 0] and pos[1] == [0, 6]
    cells, flags, pos = _step_team(dyn, cells, flags, [RIGHT, DOWN, NONE])
    cells, flags, pos = _step_team(dyn, cells, flags, [NONE, DOWN, NONE])
    assert pos[1] == [1, 6], "A2 entered the closed yellow door"
    # A1 presses yellow; the door opens one step later, so A2 passes on the step after.
    cells, flags, pos = _step_team(dyn, cells, flags, [RIGHT, NONE, NONE])
    assert pos[0] == [0, 2]
    cells, flags, pos = _step_team(dyn, cells, flags, [RIGHT, DOWN, NONE])
    assert pos[0] == [0, 2], "A1 walked into the wall at (0,3)"
    assert pos[1] == [2, 6], "A2 blocked by an open door"
    # A3 is not blocked by the yellow door, and the green door blocks only A3.
    cells, flags, pos = _step_team(dyn, cells, flags, [NONE, NONE, DOWN])
    cells, flags, pos = _step_team(dyn, cells, flags, [NONE, NONE, DOWN])
    assert pos[2] == [1, 8], "A3 entered the closed green door"


def test_red_door_blocks_a1_only(three_buttons):
    dyn = make_dynamics(three_buttons, 0, slip=0.0)  # A1 isolated: red door closed until br
    g = dyn.grid
    cells = torch.tensor([[g.cell((8, 4))]])
    flags = torch.tensor([[True, False, False]])
    out = dyn.step(cells, flags, torch.tensor([[RIGHT]]), torch.zeros(1, 1), torch.ones(1))
    assert g.positions(out.cells)[0, 0].tolist() == [8, 4]
    out = dyn.step(cells, torch.tensor([[True, True, False]]), torch.tensor([[RIGHT]]),
                   torch.zeros(1, 1), torch.ones(1))
    assert g.positions(out.cells)[0, 0].tolist() == [8, 5]


def test_slip_statistics(rendezvous2):
    g = GridTensors.build(rendezvous2)
    n = 400_000
    gen = torch.Generator().manual_seed(0)
    a = torch.full((n,), UP)
    executed = slip_actions(a, torch.rand(n, generator=gen), 0.02)
    frac = torch.bincount(executed, minlength=5).float() / n
    assert abs(frac[UP] - 0.98) < 0.002
    assert abs(frac[LEFT] - 0.01) < 0.001 and abs(frac[RIGHT] - 0.01) < 0.001
    assert frac[DOWN] == 0 and frac[NONE] == 0
    still = slip_actions(torch.full((n,), NONE), torch.rand(n, generator=gen), 0.02)
    assert (still == NONE).all()
    centre = torch.full((n,), g.cell((5, 5)))
    moved = g.positions(g.move[centre, executed])
    assert abs((moved[:, 0] == 4).float().mean() - 0.98) < 0.002


@pytest.mark.parametrize("agent, flags, event", [
    (0, [True, False, False], "br"),   # A1 after yellow: red w.p. 0.3 wherever A1 is
    (1, [False, False, False, False], "by"),  # A2 at the start: yellow w.p. 0.3
    (2, [False, False, False], "bg"),  # A3 at the start: green w.p. 0.3
])
def test_isolated_coins_fire_with_sync_prob(three_buttons, agent, flags, event):
    dyn = make_dynamics(three_buttons, agent)
    n = 100_000
    cells, _ = dyn.initial(n)
    gen = torch.Generator().manual_seed(1)
    out = dyn.step(cells, torch.tensor([flags]).expand(n, -1),
                   torch.full((n, 1), NONE), torch.rand(n, 1, generator=gen),
                   torch.rand(n, generator=gen))
    bit = 1 << dyn.propositions.index(event)
    rate = ((out.label & bit) > 0).float().mean().item()
    assert abs(rate - 0.3) < 0.01


def test_isolated_rendezvous_r_only_while_staying(rendezvous2):
    dyn = make_dynamics(rendezvous2, 0, sync_prob=1.0, slip=0.0)
    w = dyn.grid.cell(rendezvous2.rendezvous)
    cells = torch.tensor([[w - 1]])
    flags = torch.zeros(1, 3, dtype=torch.bool)
    names = []
    for a in [RIGHT, NONE, NONE]:  # arrive (r1), then stay: r fires (coin certain)
        out = dyn.step(cells, flags, torch.tensor([[a]]), torch.zeros(1, 1), torch.zeros(1))
        cells, flags = out.cells, out.flags
        names.append([p for k, p in enumerate(dyn.propositions) if int(out.label) >> k & 1])
    assert names == [["r1"], ["r"], []]


def test_scripted_traces_drive_the_global_rms_to_ua(three_buttons, rendezvous2):
    from deeprm.rm import task_rms

    for m, script, last in [(three_buttons, "three-buttons-17.actions", 17),
                            (rendezvous2, "rendezvous-16.actions", 16)]:
        trace, _, _ = run_script(m, EXAMPLES / script)
        global_rm, local_rms = task_rms(m.task, m.n_agents)
        states = global_rm.traverse(trace, sequential=True)
        assert states[last] == global_rm.uA and global_rm.uA not in states[:last]
        assert not global_rm.accepts(trace[:-1], sequential=True)
        for rm in local_rms:  # each agent's RM on its own propositions ends final too
            local = [lab & set(rm.propositions) for lab in trace]
            assert rm.accepts(local)
