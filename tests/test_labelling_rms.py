"""The two labelling functions: the paper's RMs reach uA exactly when the envs say done,
and the ``labelling`` plumbing (flag names, envs, trace collection, CLI)."""

import pytest
import torch
from torchrl.envs.utils import check_env_specs

from deeprm.envs.__main__ import main
from deeprm.envs.collect import SubgoalPolicy, collect_isolated, collect_team, next_actions
from deeprm.envs.dynamics import LABELLINGS, make_dynamics
from deeprm.envs.isolated_env import IsolatedGridEnv
from deeprm.envs.named import get_map
from deeprm.envs.play import SCRIPTS
from deeprm.envs.team_env import TeamGridEnv
from deeprm.rm import TensorRM, task_rms


# -- the paper's RMs reach uA exactly when the env says done ------------------------------------
def _biased_policy(env, gen):
    """Per env, with probability ``eps`` (spread from 0.2 to 1 over the batch) a random
    action, else a step towards the agent's current sub-goal (chosen by its flags)."""
    m, g, b = env.map, env.grid, env.batch_size[0]
    if m.task == "rendezvous":
        targets, stage = [m.rendezvous, m.goals[env.agent]], "rendezvous"
    else:
        bt = m.buttons
        targets, stage = {0: ([bt["yellow"], m.goal], "yellow"),
                          1: ([bt["green"], bt["red"]], "green"), 2: ([bt["red"]], None)}[env.agent]
    table = torch.stack([next_actions(g.move, g.cell(t)) for t in targets])
    k = None if stage is None else env.flag_names.index(stage)
    eps = torch.linspace(0.2, 1.0, b)

    def act(td):
        cells, flags = env.decode(td["state"])
        greedy = table[0 if k is None else flags[:, k].long(), cells[:, 0]]
        explore = torch.rand(b, generator=gen) < eps
        return torch.where(explore, torch.randint(0, 5, (b,), generator=gen), greedy)

    return act


@pytest.mark.parametrize("labelling", LABELLINGS)
@pytest.mark.parametrize("name, agent", [("three-buttons", 0), ("three-buttons", 1),
                                         ("three-buttons", 2), ("rendezvous", 0),
                                         ("rendezvous", 1)])
def test_local_rm_final_exactly_when_subtask_done(name, agent, labelling):
    m = get_map(name)
    rm = TensorRM(task_rms(m.task, m.n_agents)[1][agent])
    b = 300
    env = IsolatedGridEnv(m, agent, b, labelling=labelling, seed=agent)
    assert tuple(rm.alphabet) == env.propositions
    gen = torch.Generator().manual_seed(agent)
    policy = _biased_policy(env, gen)
    td = env.reset()  # stepped on the env's own tables (env.compiled), for speed
    u = torch.full((b,), rm.u0)
    active = torch.ones(b, dtype=torch.bool)
    ignored = 0  # events that leave the RM where it is
    for _ in range(400):
        uni = torch.rand(2, b, generator=gen)
        state, label, done = env.compiled.step(td["state"], policy(td), uni[0], uni[1])
        td["state"] = state
        u_next, _ = rm.step_sequential(u, label)
        assert torch.equal(rm.is_final(u_next)[active], done[active])
        ignored += int(((label != 0) & (u_next == u) & active).sum())
        u, active = u_next, active & ~done
    assert (~active).sum() >= b // 2, "too few finished episodes to test anything"
    # every gated event moves the RM; physical ones also fire at other stages (not for A3,
    # who cannot reach red before green)
    assert ignored == 0 if labelling == "gated" or (name, agent) == ("three-buttons", 2) \
        else ignored > 0


@pytest.mark.parametrize("name, labelling", [("three-buttons", "gated"),
                                             ("three-buttons", "physical"),
                                             ("rendezvous", "gated"), ("rendezvous-3", "gated")])
def test_global_rm_final_exactly_when_team_done(name, labelling):
    """Rendezvous with physical labels is left out: agents that leave W on the step ``r``
    fires give ``{l_i, r}`` in one label (see test_scripted_team_runs_physical)."""
    m = get_map(name)
    rm = TensorRM(task_rms(m.task, m.n_agents)[0])
    b = 200
    env = TeamGridEnv(m, b, labelling=labelling, seed=0)
    pol = SubgoalPolicy(m, epsilon=0.2, seed=0)
    td = env.reset()
    u = torch.full((b,), rm.u0)
    active = torch.ones(b, dtype=torch.bool)
    for _ in range(300):
        td["agents", "action"] = pol(td["cells"], td["flags"])
        td = env.step(td)["next"]
        u, _ = rm.step_sequential(u, td["label"])
        done = td["terminated"][:, 0]
        assert torch.equal(rm.is_final(u)[active], done[active])
        active &= ~done
    assert (~active).sum() >= b // 2


# -- plumbing ------------------------------------------------------------------------------------
PHYSICAL_FLAGS = {
    ("three-buttons", None): ("yellow", "green", "red", "a2_on_red", "a3_on_red", "a1_on_goal",
                              "a1_on_yellow", "a2_on_green"),
    ("three-buttons", 0): ("yellow", "red", "on_goal", "on_yellow"),
    ("three-buttons", 1): ("yellow", "green", "on_red", "red", "on_green"),
    ("three-buttons", 2): ("green", "on_red", "red"),
    ("rendezvous", None): ("a1_on_w", "a2_on_w", "rendezvous", "a1_reached", "a2_reached",
                           "a1_on_goal", "a2_on_goal"),
    ("rendezvous", 1): ("on_w", "rendezvous", "on_goal"),
}


@pytest.mark.parametrize("name, agent", list(PHYSICAL_FLAGS))
def test_flag_names_and_envs(name, agent):
    m = get_map(name)
    gated, physical = (make_dynamics(m, agent, labelling=lab) for lab in LABELLINGS)
    assert (gated.labelling, physical.labelling) == LABELLINGS
    assert physical.flag_names == PHYSICAL_FLAGS[name, agent]
    assert physical.propositions == gated.propositions
    # the flags SubgoalPolicy reads (buttons, rendezvous) keep their index
    shared = {"yellow", "green", "red", "rendezvous"}
    for k, f in enumerate(gated.flag_names):
        if f in shared:
            assert physical.flag_names[k] == f
    env = (TeamGridEnv(m, 2, labelling="physical", seed=0) if agent is None else
           IsolatedGridEnv(m, agent, 2, labelling="physical", seed=0))
    check_env_specs(env)
    assert env.labelling == "physical" and env.flag_names == physical.flag_names
    assert IsolatedGridEnv(m, 0, 1).labelling == "gated"


def test_unknown_labelling(three_buttons):
    with pytest.raises(ValueError, match="unknown labelling 'phys'.*gated, physical"):
        make_dynamics(three_buttons, labelling="phys")
    with pytest.raises(ValueError, match="gated, physical"):
        TeamGridEnv(three_buttons, 1, labelling="phys")
    with pytest.raises(ValueError, match="gated, physical"):
        IsolatedGridEnv(three_buttons, 1, 1, labelling="phys")


@pytest.mark.parametrize("labelling", LABELLINGS)
def test_collected_traces(three_buttons, rendezvous2, labelling):
    physical = labelling == "physical"
    team = collect_team(three_buttons, 64, labelling=labelling, seed=0)
    assert team.goal
    after_red = [lab for t in team.goal for lab in t[[("br" in x) for x in t].index(True):]]
    assert any({"a2lr", "a3lr"} & lab for lab in after_red) == physical
    iso = collect_isolated(rendezvous2, 0, 64, labelling=labelling, seed=0)
    # incomplete traces (timeouts, and goal-trace prefixes) reach A1's goal only if physical
    assert any("g1" in lab for t in iso.incomplete for lab in t) == physical


def test_cli_play_labelling(capsys):
    args = ["play", "rendezvous", "--actions", str(SCRIPTS / "rendezvous-16.actions"),
            "--no-slip", "--json"]
    assert main(args) == 0
    gated = capsys.readouterr().out.splitlines()
    assert main([*args, "--labelling", "physical"]) == 0
    physical = capsys.readouterr().out.splitlines()
    assert '"label": ["r"]' in gated[7] and '"label": ["l1", "l2", "r"]' in physical[7]
    with pytest.raises(SystemExit):
        main([*args, "--labelling", "nope"])
    assert "invalid choice: 'nope'" in capsys.readouterr().err
