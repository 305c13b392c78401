"""QRM relabelling, the RM-conditioned Q-networks, and RM changes in an agent's run."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict

from deeprm.config import Config
from deeprm.envs.named import get_map
from deeprm.modules.qnet import HeadsQNet, PerStateQNet, make_qnet, transfer
from deeprm.modules.qrm import QRMLoss, qrm_targets
from deeprm.rm import RewardMachine
from deeprm.rm.library import task_rms
from deeprm.rm.tensor import TensorRM, bits_to_label
from deeprm.training.agent import AgentRun
from deeprm.training.initial import no_rm
from deeprm.training.qlearners import DeepQ, TabularQ

A2 = task_rms("three-buttons", 3)[1][1]  # u0 -by-> u1 -bg-> u2 -a2br-> u3 -br-> uA, back edge


def reference_targets(rm: RewardMachine, q_next, labels, terminated, gamma):
    """Plain-Python QRM targets: for each transition and each RM state u."""
    out = []
    for b, bits in enumerate(labels):
        label = bits_to_label(bits, rm.propositions)
        row = []
        for u in rm.states:
            u2 = rm.delta_u(u, label)
            r = 1.0 if (u2 == rm.uA and u != rm.uA) else 0.0
            stop = u2 == rm.uA or terminated[b]
            v = 0.0 if stop else max(q_next[b][rm.index(u2)])
            row.append(r + gamma * v)
        out.append(row)
    return out


@pytest.mark.parametrize("rm", ["A2", "none"])
def test_targets_equal_reference_for_every_u(rm):
    """A2, and the no-RM baseline ``u0 -done-> uA`` whose labels carry the env's done bit
    (so uA is reached exactly where the env terminated)."""
    torch.manual_seed(0)
    rm = A2 if rm == "A2" else no_rm(A2.propositions)
    trm = TensorRM(rm)
    b = 64
    labels = torch.randint(0, 1 << len(A2.propositions), (b,))
    labels[:5] = torch.tensor([0, 1, 2, 4, 16])  # nothing, by, bg, a2br, br
    terminated = torch.rand(b) < 0.2
    if "done" in rm.propositions:
        labels = labels | (terminated.long() << rm.propositions.index("done"))
    q_next = torch.randn(b, trm.n_states, 5)
    got = qrm_targets(trm, q_next, labels, terminated, 0.9)
    want = reference_targets(rm, q_next.tolist(), labels.tolist(), terminated.tolist(), 0.9)
    torch.testing.assert_close(got, torch.tensor(want))
    if "done" in rm.propositions:  # from u0: 1 where terminated, else 0.9 max Q(s', u0)
        v0 = q_next[:, 0].max(-1).values
        torch.testing.assert_close(got[:, 0], torch.where(terminated, 1.0, 0.9 * v0))
        return
    # entering uA pays 1 and stops bootstrapping: u3 with label br
    u3 = A2.index("u3")
    br = torch.tensor([1 << A2.propositions.index("br")])
    t = qrm_targets(trm, torch.full((1, trm.n_states, 5), 7.0), br, torch.tensor([False]), 0.9)
    assert t[0, u3] == 1.0 and t[0, A2.index("u0")] == pytest.approx(0.9 * 7.0)


def test_double_dqn_uses_online_argmax():
    trm = TensorRM(A2)
    q_target = torch.zeros(1, trm.n_states, 5)
    q_target[0, :, 0], q_target[0, :, 1] = 5.0, 1.0
    q_online = torch.zeros(1, trm.n_states, 5)
    q_online[0, :, 1] = 3.0  # online net prefers action 1, which the target values at 1
    no_label, alive = torch.tensor([0]), torch.tensor([False])
    plain = qrm_targets(trm, q_target, no_label, alive, 0.5)
    double = qrm_targets(trm, q_target, no_label, alive, 0.5, q_next_online=q_online)
    assert plain[0, 0] == pytest.approx(2.5) and double[0, 0] == pytest.approx(0.5)


@pytest.mark.parametrize("cls", [HeadsQNet, PerStateQNet])
def test_qnets_give_every_state_and_train(cls):
    torch.manual_seed(0)
    net = cls(50, 50, 4, 5, hidden=16, embed=8)
    obs = torch.randint(0, 50, (32, 2))
    assert net(obs).shape == (32, 4, 5)
    loss = QRMLoss(net, TensorRM(RewardMachine(("a",), ("u0", "u1", "u2", "uA"), "u0", "uA",
                                               ())))
    td = TensorDict({"observation": obs, "action": torch.randint(0, 5, (32,)),
                     "label": torch.zeros(32, dtype=torch.long),
                     "terminated": torch.zeros(32, dtype=torch.bool),
                     "next": {"observation": obs}}, batch_size=[32])
    opt = torch.optim.Adam(net.parameters(), lr=1e-2)
    first = float(loss(td)["loss"].detach())
    for _ in range(50):
        value = loss(td)["loss"]
        opt.zero_grad()
        value.backward()
        opt.step()
    assert float(loss(td)["loss"].detach()) < first  # targets are 0.9 * Qbar: the loss shrinks


def test_per_state_nets_are_independent():
    torch.manual_seed(0)
    net = PerStateQNet(10, 10, 3, 5, hidden=8, embed=4)
    obs = torch.randint(0, 10, (4, 2))
    net(obs)[:, 1].sum().backward()
    assert net.w1.grad[1].abs().sum() > 0
    assert net.w1.grad[0].abs().sum() == 0 and net.w1.grad[2].abs().sum() == 0


@pytest.mark.parametrize("kind", ["heads", "per-state"])
def test_transfer_keeps_surviving_states(kind):
    torch.manual_seed(0)
    old, new = make_qnet(kind, 10, 10, 3, 5, 8, 4), make_qnet(kind, 10, 10, 4, 5, 8, 4)
    obs = torch.randint(0, 10, (6, 2))
    transfer(old, new, {0: 0, 3: 2})
    qo, qn = old(obs), new(obs)
    torch.testing.assert_close(qn[:, 0], qo[:, 0])
    torch.testing.assert_close(qn[:, 3], qo[:, 2])
    assert not torch.allclose(qn[:, 1], qo[:, 1])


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


def test_rm_change_rebuilds_heads_and_keeps_replay():
    cfg = Config(task="three-buttons").replace(n_envs=3, learning_starts=10**9)
    m = get_map("three-buttons")
    props = A2.propositions
    run = AgentRun(cfg, m, 1, RewardMachine.trivial(props), learn=True,
                   device=torch.device("cpu"), seed=0)
    for _ in range(20):
        run.step()
    assert len(run.q.replay) == 60
    assert run.q.net(torch.zeros(1, 2, dtype=torch.long)).shape == (1, 2, 5)
    by, bg = 1 << props.index("by"), 1 << props.index("bg")
    run.tracker.load_state({"u": run.tracker.rm_state.clone(),  # the envs' traces so far
                            "trace": torch.tensor([[by, 0], [by, bg], [0, 0]]),
                            "len": torch.tensor([1, 2, 0])})
    run.set_rm(A2)
    assert run.q.net(torch.zeros(1, 2, dtype=torch.long)).shape == (1, A2.n_states, 5)
    assert len(run.q.replay) == 60  # labels, not RM states: still valid
    assert run.u.tolist() == [A2.index("u1"), A2.index("u2"), A2.index("u0")]
    assert [ev.rm for ev in run.stats.history] == [RewardMachine.trivial(props), A2]
    sample = run.q.replay.sample()
    assert torch.isfinite(run.q.loss(sample)["loss"])


@pytest.mark.parametrize("restart", [False, True])
def test_epsilon_restarts_on_an_rm_change_only_if_asked(restart):
    cfg = Config(task="three-buttons").replace(n_envs=2, learning_starts=10**9,
                              eps_decay=100, eps_restart=restart)
    run = AgentRun(cfg, get_map("three-buttons"), 1, RewardMachine.trivial(A2.propositions),
                   learn=True, device=torch.device("cpu"), seed=0)
    assert run.epsilon == cfg.learner.eps_start  # no goal trace yet: explore fully
    run.set_rm(A2)
    for _ in range(100):
        run.step()
    assert run.epsilon == pytest.approx(cfg.learner.eps_end)
    run.set_rm(RewardMachine.trivial(A2.propositions))
    assert run.epsilon == pytest.approx(cfg.learner.eps_start if restart else cfg.learner.eps_end)



@pytest.mark.parametrize("tau", [0.0, 0.25])
def test_target_parameters_follow_torchrl_updaters(tau):
    """Hard copies every ``target_update`` gradient steps (clocked over the whole run, so a
    relearn keeps the schedule), or Polyak averaging with ``--tau``."""
    cfg = Config().replace(learning_starts=1, batch_size=8, target_update=3,
                              tau=tau)
    q = DeepQ(cfg.learner, 5, 5, TensorRM(A2), torch.device("cpu"))
    batch = TensorDict({"observation": torch.zeros(8, 2, dtype=torch.long),
                        "action": torch.zeros(8, dtype=torch.long),
                        "label": torch.zeros(8, dtype=torch.long),
                        "terminated": torch.zeros(8, dtype=torch.bool),
                        "done": torch.zeros(8, dtype=torch.bool),
                        "next": {"observation": torch.ones(8, 2, dtype=torch.long)}}, [8])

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
