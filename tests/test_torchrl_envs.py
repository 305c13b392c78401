"""The TorchRL wrappers: specs, seeding, partial resets, fast paths equal the reference."""

import pytest
import torch
from torchrl.envs.utils import check_env_specs

from deeprm.envs.compiled import CompiledIsolated, FastTeam
from deeprm.envs.dynamics import make_dynamics
from deeprm.envs.isolated_env import IsolatedGridEnv
from deeprm.envs.named import get_map
from deeprm.envs.team_env import TeamGridEnv

MAPS = ["three-buttons", "rendezvous", "rendezvous-10"]


@pytest.mark.parametrize("name", MAPS)
def test_team_env_specs(name):
    env = TeamGridEnv(get_map(name), 4, seed=0)
    check_env_specs(env)
    td = env.reset()
    n = env.n_agents
    assert td["agents", "observation"].shape == (4, n, env.obs_dim)
    assert env.full_action_spec["agents", "action"].shape == (4, n)


@pytest.mark.parametrize("name, agent", [("three-buttons", 0), ("three-buttons", 1),
                                         ("three-buttons", 2), ("rendezvous", 1),
                                         ("rendezvous-10", 9)])
def test_isolated_env_specs(name, agent):
    env = IsolatedGridEnv(get_map(name), agent, 3, seed=0)
    check_env_specs(env)
    assert env.reset()["observation"].shape == (3, env.obs_dim)


def _rollout(env, seed, steps=60):
    env.set_seed(seed)
    torch.manual_seed(seed)  # the random policy samples from the action spec
    return env.rollout(steps, break_when_any_done=False)


@pytest.mark.parametrize("make", [
    lambda: TeamGridEnv(get_map("three-buttons"), 8),
    lambda: IsolatedGridEnv(get_map("three-buttons"), 1, 8),
])
def test_same_seed_same_rollout(make):
    a, b, c = _rollout(make(), 3), _rollout(make(), 3), _rollout(make(), 4)
    assert (a == b).all()
    assert not torch.equal(a["next", "cells" if "cells" in a else "state"],
                           c["next", "cells" if "cells" in c else "state"])


@pytest.mark.parametrize("name", MAPS)
def test_fast_team_equals_reference(name):
    m = get_map(name)
    ref, fast = make_dynamics(m), FastTeam(make_dynamics(m))
    gen = torch.Generator().manual_seed(0)
    b, n = 2048, ref.n_movers
    c1, f1 = ref.initial(b)
    c2, f2 = fast.initial(b)
    labels = torch.zeros((), dtype=torch.long)
    for _ in range(150):
        a = torch.randint(0, 5, (b, n), generator=gen)
        u = torch.rand(b, n + 1, generator=gen) ** 0.2  # push mass towards slips
        o1 = ref.step(c1, f1, a, u[:, :-1], u[:, -1])
        o2 = fast.step(c2, f2, a, u[:, :-1], u[:, -1])
        for x, y in zip(o1, o2, strict=True):
            assert torch.equal(x, y)
        c1, f1, c2, f2 = o1.cells, o1.flags, o2.cells, o2.flags
        labels = labels | o1.label.unique().sum()
    assert labels != 0, "no event in the whole comparison: the test would prove nothing"


@pytest.mark.parametrize("name, agent", [("three-buttons", 0), ("three-buttons", 1),
                                         ("three-buttons", 2), ("rendezvous", 0)])
def test_compiled_isolated_equals_reference(name, agent):
    ref = make_dynamics(get_map(name), agent)
    comp = CompiledIsolated(ref)
    gen = torch.Generator().manual_seed(agent)
    b = 2048
    cells, flags = ref.initial(b)
    s = comp.initial(b)
    seen = torch.zeros((), dtype=torch.long)
    for _ in range(150):
        a = torch.randint(0, 5, (b, 1), generator=gen)
        u = torch.rand(b, 2, generator=gen)
        out = ref.step(cells, flags, a, u[:, :1], u[:, 1])
        s, label, done = comp.step(s, a[:, 0], u[:, 0], u[:, 1])
        c2, f2 = comp.decode(s)
        assert torch.equal(out.cells, c2) and torch.equal(out.flags, f2)
        assert torch.equal(out.label, label) and torch.equal(out.done, done)
        cells, flags = out.cells, out.flags
        seen = seen | label.sum()
    assert seen != 0


def test_partial_reset_only_touches_masked_entries():
    env = TeamGridEnv(get_map("rendezvous"), 4, seed=0)
    td = env.rollout(5, break_when_any_done=False)[..., -1]["next"]
    moved = td["cells"].clone()
    td["_reset"] = torch.tensor([[True], [False], [True], [False]])
    out = env.reset(td)
    start = env.reset()["cells"]
    assert torch.equal(out["cells"][0], start[0]) and torch.equal(out["cells"][2], start[2])
    assert torch.equal(out["cells"][1], moved[1]) and torch.equal(out["cells"][3], moved[3])
    assert (out["step_count"][[1, 3]] == 5).all() and (out["step_count"][[0, 2]] == 0).all()


def test_isolated_truncates_at_max_steps():
    env = IsolatedGridEnv(get_map("rendezvous"), 0, 2, max_steps=7, seed=0)
    td = env.reset()
    for _ in range(7):
        td["action"] = torch.full((2,), 4)
        td = env.step(td)["next"]
    assert td["truncated"].all() and td["done"].all() and not td["terminated"].any()


def test_team_reward_on_goal(three_buttons):
    from deeprm.envs.play import load_actions
    from tests.test_dynamics import EXAMPLES

    env = TeamGridEnv(three_buttons, 1, slip=0.0, seed=0)
    td = env.reset()
    rewards = []
    for row in load_actions(EXAMPLES / "three-buttons-17.actions", 3):
        td["agents", "action"] = torch.tensor([row])
        nxt = env.step(td)["next"]
        rewards.append(nxt["agents", "reward"][0, :, 0].tolist())
        td = nxt
    assert rewards[-1] == [1.0, 1.0, 1.0] and all(r == [0.0] * 3 for r in rewards[:-1])
    assert bool(td["terminated"].item())


def test_bad_env_arguments(three_buttons):
    with pytest.raises(ValueError, match="agent 5 out of range"):
        IsolatedGridEnv(three_buttons, 5)
    with pytest.raises(ValueError, match="batch_size"):
        TeamGridEnv(three_buttons, 0)
    with pytest.raises(ValueError, match="slip"):
        TeamGridEnv(three_buttons, 1, slip=1.5)
