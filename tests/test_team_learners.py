"""The batched team learner equals N separate learners: RM steps, Q-values, the QRM loss and
its gradients, Adam's steps, the tabular update; a relearn of one agent leaves the others
untouched."""

from __future__ import annotations

import copy

import pytest
import torch
from tensordict import TensorDict

from deeprm.config import Config
from deeprm.modules.batched_adam import BatchedAdam, clip_grad_norm_per_agent
from deeprm.modules.qnet import make_qnet
from deeprm.modules.qrm import QRMLoss
from deeprm.modules.team_qnet import TeamQNet
from deeprm.modules.team_qrm import TeamQRMLoss
from deeprm.rm import RewardMachine
from deeprm.rm.library import task_rms
from deeprm.rm.machine import Edge
from deeprm.rm.team_tensor import TeamRM
from deeprm.rm.tensor import TensorRM
from deeprm.training.nstep import nstep_transitions
from deeprm.training.qlearners import TabularQ
from deeprm.training.team_learners import TeamDeepQ, TeamTabularQ
from deeprm.training.team_replay import TeamReplay

RMS = task_rms("three-buttons", 3)[1]  # 3 agents' RMs: 4, 5 and 4 states, own alphabets
TRMS = [TensorRM(rm) for rm in RMS]
H = W = 6


def labels_for(trms, b: int, gen: torch.Generator, n: int | None = None) -> torch.Tensor:
    shape = (b,) if n is None else (b, n)
    return torch.stack([torch.randint(0, 1 << len(t.alphabet), shape, generator=gen)
                        for t in trms])


def team_batch(trms, b: int, seed: int = 0, n: int | None = None) -> TensorDict:
    g = torch.Generator().manual_seed(seed)
    k = len(trms)
    out = {"observation": torch.randint(0, H, (k, b, 2), generator=g),
           "action": torch.randint(0, 5, (k, b), generator=g),
           "label": labels_for(trms, b, g, n),
           "terminated": torch.rand(k, b, generator=g) < 0.2,
           "next": {"observation": torch.randint(0, H, (k, b, 2), generator=g)}}
    if n is not None:
        out["steps"] = torch.randint(1, n + 1, (k, b), generator=g)
    return TensorDict(out, batch_size=[k, b])


def test_team_rm_steps_as_each_agents_rm():
    team = TeamRM(TRMS, capacity=7)
    g = torch.Generator().manual_seed(1)
    lab = labels_for(TRMS, 50, g)
    u = torch.stack([torch.randint(0, t.n_states, (50,), generator=g) for t in TRMS])
    u_next, r = team.step(u, lab)
    all_next, all_r = team.step_all(lab)
    for i, t in enumerate(TRMS):
        want_u, want_r = t.step(u[i], lab[i])
        assert torch.equal(u_next[i], want_u) and torch.equal(r[i], want_r)
        each_u, each_r = t.step_all(lab[i])
        assert torch.equal(all_next[i, :, : t.n_states], each_u)
        assert torch.equal(all_r[i, :, : t.n_states], each_r)
        assert team.valid[i].tolist() == [k < t.n_states and k != t.uA for k in range(7)]


@pytest.mark.parametrize("kind", ["per-state", "heads"])
@pytest.mark.parametrize("opts", [{}, {"double": True}, {"advantage": 0.3}, {"n": 3}])
def test_team_loss_and_gradients_equal_separate_learners(kind, opts):
    n = opts.pop("n", None)
    torch.manual_seed(0)
    nets = [make_qnet(kind, H, W, t.n_states, 5, 16, 8) for t in TRMS]
    team_net = TeamQNet(kind, len(TRMS), H, W, 6, 5, 16, 8)
    for i, net in enumerate(nets):
        team_net.load_agent(i, net)
    team_loss = TeamQRMLoss(team_net, TeamRM(TRMS, capacity=6), gamma=0.9, **opts)
    # different target parameters than online ones, the same on both sides
    with torch.no_grad():
        for p in team_loss._target_network.parameters():
            p.add_(0.1 * torch.randn_like(p))
    batch = team_batch(TRMS, 32, n=n)
    out = team_loss(batch)
    out["loss"].backward()
    for i, (net, t) in enumerate(zip(nets, TRMS, strict=True)):
        single = QRMLoss(net, t, gamma=0.9, **opts)
        probe = TeamQNet(kind, len(TRMS), H, W, 6, 5, 16, 8)
        # the single loss's target: agent i's slice of the team target
        for name, p in team_loss._target_network.named_parameters():
            getattr(probe, name).data.copy_(p.data)
        with torch.no_grad():
            for (name, tp) in single._target_network.named_parameters():
                tp.copy_(_slice_param(probe, i, name, tp.shape, kind))
        sub = batch[i]
        if n is not None:
            sub = sub.clone()
        loss = single(sub)["loss"]
        torch.testing.assert_close(out["loss_per_agent"][i], loss.detach())
        loss.backward()
        for name, p in net.named_parameters():
            got = _slice_param(team_net, i, name, p.shape, kind, grad=True)
            torch.testing.assert_close(got, p.grad, rtol=1e-4, atol=1e-6)
    # the padding entries get no gradient (masked out of every agent's loss)
    if kind == "per-state":
        for i, t in enumerate(TRMS):
            assert not team_net.w2.grad[i, t.n_states:].any()


def _slice_param(team: TeamQNet, i: int, name: str, shape, kind: str, grad: bool = False
                 ) -> torch.Tensor:
    """Agent ``i``'s part of ``team`` as the single net's parameter ``name``."""
    get = (lambda t: t.grad) if grad else (lambda t: t.data)
    k = shape[0]
    if kind == "per-state":
        return get(getattr(team, name))[i, :k]
    m = {"row.weight": "row", "col.weight": "col", "torso.1.weight": "w1",
         "torso.1.bias": "b1", "heads.weight": "w2", "heads.bias": "b2"}[name]
    t = get(getattr(team, m))[i]
    if m == "w1":
        return t.T
    if m == "b1":
        return t[0]
    if m == "w2":
        return t[:, :k].T
    if m == "b2":
        return t[0, :k]
    return t


def test_batched_adam_and_clipping_equal_separate_optimizers_through_a_reset():
    torch.manual_seed(0)
    n, shape = 3, (4, 5)
    single = [torch.nn.Parameter(torch.randn(shape)) for _ in range(n)]
    team = torch.nn.Parameter(torch.stack([p.detach().clone() for p in single]))
    optims = [torch.optim.Adam([p], lr=0.01) for p in single]
    batched = BatchedAdam([team], n, lr=0.01)
    for step in range(6):
        grads = torch.randn(n, *shape) * 10
        if step == 3:  # agent 1 is re-initialised: a fresh optimizer on its side
            with torch.no_grad():
                single[1].normal_()
                team[1] = single[1]
            optims[1] = torch.optim.Adam([single[1]], lr=0.01)
            batched.reset_agent(1)
        for i, p in enumerate(single):
            p.grad = grads[i].clone()
            torch.nn.utils.clip_grad_norm_([p], 10.0)
            optims[i].step()
        team.grad = grads.clone()
        clip_grad_norm_per_agent([team], 10.0, n)
        batched.step()
        for i, p in enumerate(single):
            torch.testing.assert_close(team[i].detach(), p.detach(), rtol=1e-5, atol=1e-6)


def test_a_relearn_of_one_agent_leaves_the_others_untouched():
    cfg = Config.make(learning_starts=1, batch_size=8, qnet="per-state").learner
    torch.manual_seed(0)
    q = TeamDeepQ(cfg, H, W, TRMS, torch.device("cpu"))
    for step in range(1, 4):
        q.observe(team_batch(TRMS, 8, seed=step).set("done", torch.zeros(3, 8, dtype=torch.bool)),
                  step)
    before = [p.detach().clone() for p in q.net.parameters()]
    target = [p.detach().clone() for p in q.loss._target_network.parameters()]
    adam = copy.deepcopy(q.optim.state_dict())
    obs = torch.randint(0, H, (3, 10, 2))
    values = q.net(obs).detach()
    bigger = TensorRM(RewardMachine.trivial(RMS[1].propositions))
    q.reset(1, bigger)
    for old, new, told, tnew in zip(before, q.net.parameters(), target,
                                    q.loss._target_network.parameters(), strict=True):
        for i in (0, 2):
            assert torch.equal(old[i], new[i]) and torch.equal(told[i], tnew[i])
        assert not torch.equal(old[1], new[1])
        assert torch.equal(new[1], tnew[1])  # the new Q's target starts equal to it
    assert q.optim.steps.tolist() == [3, 0, 3]
    for m_old, m_new in zip(adam["exp_avg"], q.optim.exp_avg, strict=True):
        assert torch.equal(m_old[0], m_new[0]) and not m_new[1].any()
    # a larger RM for agent 2 grows the team's capacity: the others' Q-values stay
    grown = RMS[1].n_states + 3
    chain = _chain_rm(RMS[0].propositions, grown)
    q.reset(0, TensorRM(chain))
    assert q.net.capacity == grown
    after = q.net(obs).detach()
    torch.testing.assert_close(after[2, :, : values.shape[2]], values[2])


def _chain_rm(props, n_states: int) -> RewardMachine:
    """u0 -p-> u1 -p-> ... -> uA: an RM of ``n_states`` states over ``props``."""
    p = sorted(props)[0]
    names = tuple(f"u{k}" for k in range(n_states - 1)) + ("uA",)
    edges = tuple(Edge(names[k], names[k + 1], (p,)) for k in range(n_states - 1))
    return RewardMachine(tuple(props), names, "u0", "uA", edges)


def test_team_tabular_update_equals_separate_tables():
    cfg = Config.make(agent="tabular", alpha=0.5).learner
    team = TeamTabularQ(cfg, H, W, TRMS, torch.device("cpu"))
    singles = [TabularQ(cfg, H, W, t, torch.device("cpu")) for t in TRMS]
    g = torch.Generator().manual_seed(0)
    for i, s in enumerate(singles):
        s.q = torch.rand(s.q.shape, generator=g)
        team.q[i, :, : TRMS[i].n_states] = s.q
    batch = team_batch(TRMS, 1, seed=3)  # one env: no duplicate cells within a step
    team.observe(batch, 0)
    for i, s in enumerate(singles):
        s.observe(batch[i], 0)
        torch.testing.assert_close(team.q[i, :, : TRMS[i].n_states], s.q)


def test_team_n_step_transitions_equal_each_agents():
    window = [team_batch(TRMS, 5, seed=t).set("done", torch.rand(3, 5) < 0.3)
              for t in range(4)]
    team = nstep_transitions(window)
    for i in range(3):
        one = nstep_transitions([w[i] for w in window])
        for key in one.keys(True, True):
            assert torch.equal(team[i][key], one[key]), key


@pytest.mark.slow
def test_the_compiled_loss_equals_the_eager_one():
    """``--compile on``: torch.compile of the team loss gives the eager loss and gradients."""
    torch.manual_seed(0)
    net = TeamQNet("per-state", len(TRMS), H, W, 6, 5, 16, 8)
    for i, t in enumerate(TRMS):
        net.load_agent(i, make_qnet("per-state", H, W, t.n_states, 5, 16, 8))
    loss = TeamQRMLoss(net, TeamRM(TRMS, capacity=6))
    batch = team_batch(TRMS, 32)
    eager = loss(batch)
    eager["loss"].backward()
    grads = [p.grad.clone() for p in net.parameters()]
    net.zero_grad()
    compiled = torch.compile(loss)(batch)
    compiled["loss"].backward()
    torch.testing.assert_close(compiled["loss_per_agent"], eager["loss_per_agent"])
    for p, g in zip(net.parameters(), grads, strict=True):
        torch.testing.assert_close(p.grad, g, rtol=1e-4, atol=1e-6)


def test_the_team_replay_keeps_each_agents_transitions_apart():
    """A ring per agent: the newest ``capacity`` transitions stay (wrapping around), each
    agent samples only its own, and a saved replay loads to the same contents."""
    replay = TeamReplay(capacity=10, n_agents=3)
    for t in range(7):  # 7 x 2 transitions per agent: wraps around once
        obs = torch.tensor([[[100 * i + 2 * t + e, 0] for e in range(2)] for i in range(3)])
        replay.extend(TensorDict({"observation": obs, "next": {"observation": obs + 1}},
                                 batch_size=[3, 2]))
    assert len(replay) == 10
    stored = replay.stored()["observation"][..., 0]
    for i in range(3):
        assert sorted(stored[i].tolist()) == [100 * i + k for k in range(4, 14)]
    sample = replay.sample(50, torch.Generator().manual_seed(0))
    assert sample.batch_size == (3, 50)
    for i in range(3):
        got = sample["observation"][i, :, 0]
        assert ((got >= 100 * i + 4) & (got < 100 * i + 14)).all()
        assert torch.equal(sample["next", "observation"][i], sample["observation"][i] + 1)
    copy = TeamReplay(capacity=10, n_agents=3)
    copy.load_state_dict(replay.state_dict())
    assert torch.equal(copy.stored()["observation"], replay.stored()["observation"])
    assert (copy.cursor, len(copy)) == (replay.cursor, len(replay))


@pytest.mark.parametrize("k", [1, 3])
def test_gradient_steps_set_the_updates_per_iteration(k):
    """``--gradient-steps k``: k gradient steps (and k target-clock ticks) per iteration."""
    cfg = Config.make(learning_starts=1, batch_size=8, gradient_steps=k).learner
    q = TeamDeepQ(cfg, H, W, TRMS, torch.device("cpu"))
    batch = team_batch(TRMS, 4).set("done", torch.zeros(3, 4, dtype=torch.bool))
    for step in range(1, 6):
        assert q.observe(batch, step) is not None
    assert q.updates == 5 * k
    assert q.optim.steps.tolist() == [5.0 * k] * 3
