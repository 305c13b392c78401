"""The Q-learners (deeprm.training.qlearners) and their use by an agent: the tabular update,
the replay surviving an RM change, epsilon restarts, TorchRL target updaters, the n-step
window."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict

from deeprm.config import Config
from deeprm.envs.named import get_map
from deeprm.rm import RewardMachine
from deeprm.rm.library import task_rms
from deeprm.rm.tensor import TensorRM
from deeprm.training.qlearners import DeepQ, TabularQ
from deeprm.training.team import Team

A2 = task_rms("three-buttons", 3)[1][1]  # u0 -by-> u1 -bg-> u2 -a2br-> u3 -br-> uA, back edge


def test_tabular_update_is_alpha_step_for_every_state():
    cfg = Config.make(agent="tabular", alpha=0.5, gamma=0.9)
    trm = TensorRM(A2)
    tab = TabularQ(cfg.learner, 10, 10, trm, device=torch.device("cpu"))
    tab.q.fill_(1.0)
    bg = 1 << A2.propositions.index("bg")
    batch = TensorDict({"observation": torch.tensor([[0, 0]]), "action": torch.tensor([2]),
                        "label": torch.tensor([bg]), "terminated": torch.tensor([False]),
                        "next": {"observation": torch.tensor([[1, 0]])}}, batch_size=[1])
    tab.observe(batch, 0)
    # every u but uA: target 0.9 * max Q(s', u') = 0.9, so Q <- 1 + 0.5 (0.9 - 1)
    for u in range(trm.n_states):
        want = 1.0 if u == trm.uA else 0.95
        assert float(tab.q[0, u, 2]) == pytest.approx(want)
    assert float(tab.q[0, 0, 1]) == 1.0  # other actions untouched


def make_team(cfg: Config, learn: bool = True) -> Team:
    m = get_map("three-buttons")
    rms = [RewardMachine.trivial(p) for p in (r.propositions for r in task_rms(
        "three-buttons", 3)[1])]
    return Team(cfg, m, rms, learn=learn, device=torch.device("cpu"), seed=0)


def test_rm_change_rebuilds_heads_and_keeps_replay():
    cfg = Config(task="three-buttons").replace(n_envs=3, learning_starts=10**9)
    team = make_team(cfg)
    for _ in range(20):
        team.step()
    q = team.learner
    assert len(q.replay) == 60
    assert q.net(torch.zeros(3, 1, 2, dtype=torch.long)).shape == (3, 1, 2, 5)
    props = A2.propositions
    by, bg = 1 << props.index("by"), 1 << props.index("bg")
    state = team.tracker.state()
    state["trace"] = torch.zeros(3, 3, 2, dtype=torch.long)
    state["trace"][1] = torch.tensor([[by, 0], [by, bg], [0, 0]])  # agent 2's envs' traces
    state["len"][1] = torch.tensor([1, 2, 0])
    team.tracker.load_state(state)
    team.set_rm(1, A2)
    # the team's state axis grew to A2's states; agent 2's slice is A2's, others unchanged
    assert q.net(torch.zeros(3, 1, 2, dtype=torch.long)).shape == (3, 1, A2.n_states, 5)
    assert q.rm.n_states.tolist() == [2, A2.n_states, 2]
    assert len(q.replay) == 60  # labels, not RM states: still valid
    assert team.tracker.u[1].tolist() == [A2.index("u1"), A2.index("u2"), A2.index("u0")]
    assert [ev.rm for ev in team.agents[1].stats.history] == [
        RewardMachine.trivial(props), A2]
    assert torch.isfinite(q.loss(q.replay.sample(8, q.gen))["loss"])


@pytest.mark.parametrize("restart", [False, True])
def test_epsilon_restarts_on_an_rm_change_only_if_asked(restart):
    cfg = Config(task="three-buttons").replace(n_envs=2, learning_starts=10**9,
                                               eps_decay=100, eps_restart=restart)
    team = make_team(cfg)
    agent = team.agents[1]
    assert agent.epsilon(team.steps) == cfg.learner.eps_start  # no goal trace: explore
    team.set_rm(1, A2)
    for _ in range(100):
        team.step()
    assert agent.epsilon(team.steps) == pytest.approx(cfg.learner.eps_end)
    team.set_rm(1, RewardMachine.trivial(A2.propositions))
    want = cfg.learner.eps_start if restart else cfg.learner.eps_end
    assert agent.epsilon(team.steps) == pytest.approx(want)


def empty_batch(b: int) -> TensorDict:
    """``b`` transitions from cell (0, 0) to (1, 1) with the empty label, none ending."""
    return TensorDict({"observation": torch.zeros(b, 2, dtype=torch.long),
                       "action": torch.zeros(b, dtype=torch.long),
                       "label": torch.zeros(b, dtype=torch.long),
                       "terminated": torch.zeros(b, dtype=torch.bool),
                       "done": torch.zeros(b, dtype=torch.bool),
                       "next": {"observation": torch.ones(b, 2, dtype=torch.long)}}, [b])


@pytest.mark.parametrize("tau", [0.0, 0.25])
def test_target_parameters_follow_torchrl_updaters(tau):
    """Hard copies every ``target_update`` gradient steps (clocked over the whole run, so a
    relearn keeps the schedule), or Polyak averaging with ``--tau``."""
    cfg = Config().replace(learning_starts=1, batch_size=8, target_update=3, tau=tau)
    q = DeepQ(cfg.learner, 5, 5, TensorRM(A2), torch.device("cpu"))
    batch = empty_batch(8)

    def flat(params) -> torch.Tensor:
        return torch.cat([p.detach().flatten() for p in params.values(True, True)])

    for step in range(1, 7):
        target_before = flat(q.loss.target_value_network_params)
        q.observe(batch, step)
        online, target = flat(q.loss.value_network_params), \
            flat(q.loss.target_value_network_params)
        if tau:
            torch.testing.assert_close(target, (1 - tau) * target_before + tau * online)
        elif step % 3 == 0:
            assert torch.equal(target, online)
        else:
            assert torch.equal(target, target_before) and not torch.equal(target, online)
    if not tau:  # a relearn mid-period: the next copy still comes at gradient step 9
        q.observe(batch, 7)
        q.reset(TensorRM(A2))
        q.observe(batch, 8)
        assert not torch.equal(flat(q.loss.value_network_params),
                               flat(q.loss.target_value_network_params))
        q.observe(batch, 9)
        assert torch.equal(flat(q.loss.value_network_params),
                           flat(q.loss.target_value_network_params))


def test_window_cuts_at_episode_ends_and_survives_a_checkpoint():
    cfg = Config().replace(n_step=3, buffer_size=100, learning_starts=10**9)
    q = DeepQ(cfg.learner, 5, 5, TensorRM(A2), torch.device("cpu"))
    # two envs; env 0's episode ends after t=1 (done), env 1 never ends; obs encode t
    ends = [[False, False], [True, False], [False, False], [False, False], [False, False]]
    for t, done in enumerate(ends):
        q.observe(TensorDict({
            "observation": torch.tensor([[t, 0], [t, 1]]), "action": torch.tensor([0, 1]),
            "label": torch.tensor([1 << t, 1 << t]),
            "terminated": torch.tensor([done[0], False]), "done": torch.tensor(done),
            "next": {"observation": torch.tensor([[t + 1, 0], [t + 1, 1]])}},
            batch_size=[2]), step=t)
        if t == 2:
            saved = q.state_dict()
    stored = q.replay[:]  # transitions from t = 0, 1, 2 (two envs each, step-major)
    assert len(stored) == 6
    assert stored["steps"].tolist() == [2, 3, 1, 3, 3, 3]
    assert stored["label"].tolist() == [[1, 2, 0], [1, 2, 4], [2, 0, 0], [2, 4, 8],
                                        [4, 8, 16], [4, 8, 16]]
    assert stored["terminated"].tolist() == [True, False, True, False, False, False]
    assert stored["next", "observation"][:, 0].tolist() == [2, 3, 2, 4, 5, 5]
    # a resumed learner holds the same window: the next n-step transition is the same
    r = DeepQ(cfg.learner, 5, 5, TensorRM(A2), torch.device("cpu"))
    r.load_state_dict(saved)
    assert len(r.window) == 2 and r.window[-1]["observation"][0, 0] == 2


def test_n_step_needs_the_deep_agent():
    with pytest.raises(ValueError, match="--n-step"):
        Config.make(agent="tabular", n_step=3).validate()


def test_a_deep_learner_warns_of_nothing():
    """TorchRL warns when target parameters are read without an updater: DeepQ associates
    one before any is read, so a run's stderr stays clean."""
    import warnings

    cfg = Config.make(learning_starts=1, batch_size=4).learner
    batch = empty_batch(4)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        q = DeepQ(cfg, 5, 5, TensorRM(A2), torch.device("cpu"))
        assert q.observe(batch, 1) is not None
        q.reset(TensorRM(A2))
        q.load_state_dict(q.state_dict())
