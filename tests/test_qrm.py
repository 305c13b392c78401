"""QRM as counterfactual relabelling (deeprm.modules.qrm): one-step and n-step targets for
every RM state against plain-Python references, Double DQN and advantage learning."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict

from deeprm.modules.qrm import QRMLoss, qrm_targets, qrm_targets_n
from deeprm.rm import RewardMachine
from deeprm.rm.library import task_rms
from deeprm.rm.tensor import TensorRM, bits_to_label
from deeprm.training.initial import no_rm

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


def reference(rm: RewardMachine, q_next, labels, steps, terminated, gamma):
    """Plain Python: from each u walk the first k labels; gamma^j on entering uA at step j;
    bootstrap gamma^k max Q(s_{t+k}, u_k) unless uA was reached or the env terminated."""
    out = []
    for b, row_labels in enumerate(labels):
        row = []
        for u in rm.states:
            ret, v, stop = 0.0, u, u == rm.uA
            for j in range(steps[b]):
                if stop:
                    break
                v2 = rm.delta_u(v, bits_to_label(row_labels[j], rm.propositions))
                if v2 == rm.uA:
                    ret += gamma ** j
                    stop = True
                v = v2
            if not stop and not terminated[b]:
                ret += gamma ** steps[b] * max(q_next[b][rm.index(v)])
            row.append(ret)
        out.append(row)
    return out


@pytest.mark.parametrize("rm", ["A2", "none"])
def test_nstep_targets_equal_reference_for_every_u(rm):
    """A2, and the no-RM baseline ``u0 -done-> uA``, whose done bit is on the label of the
    step where the env terminated."""
    torch.manual_seed(1)
    rm = A2 if rm == "A2" else no_rm(A2.propositions)
    trm, b, n = TensorRM(rm), 256, 4
    # labels drawn from the RM's events and the empty label, so chains of edges occur
    events = torch.tensor([0, 0, 1, 2, 4, 8, 16])
    labels = events[torch.randint(0, len(events), (b, n))]
    steps = torch.randint(1, n + 1, (b,))
    terminated = (torch.rand(b) < 0.3) & (steps < n)  # an env's end cuts the window
    if "done" in rm.propositions:
        last = torch.arange(n)[None] == (steps - 1)[:, None]
        labels = labels | ((last & terminated[:, None]).long()
                           << rm.propositions.index("done"))
    q_next = torch.randn(b, trm.n_states, 5)
    got = qrm_targets_n(trm, q_next, labels, steps, terminated, 0.9)
    want = reference(rm, q_next.tolist(), labels.tolist(), steps.tolist(),
                     terminated.tolist(), 0.9)
    torch.testing.assert_close(got, torch.tensor(want))
    if rm is not A2:
        return
    # a chain within one window: from u1, bg then a2br then br pays 0.9^2 at step 2
    chain = torch.tensor([[2, 4, 16, 0]])
    t = qrm_targets_n(trm, torch.zeros(1, trm.n_states, 5), chain, torch.tensor([4]),
                      torch.tensor([False]), 0.9)
    assert t[0, A2.index("u1")] == pytest.approx(0.81)
    assert t[0, A2.index("u0")] == 0.0


def test_one_step_equals_qrm_targets():
    torch.manual_seed(2)
    trm, b = TensorRM(A2), 64
    labels = torch.randint(0, 32, (b,))
    terminated = torch.rand(b) < 0.2
    q_next = torch.randn(b, trm.n_states, 5)
    one = qrm_targets(trm, q_next, labels, terminated, 0.9)
    n1 = qrm_targets_n(trm, q_next, labels[:, None], torch.ones(b, dtype=torch.long),
                       terminated, 0.9)
    torch.testing.assert_close(one, n1)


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


def test_advantage_learning_lowers_only_non_greedy_targets():
    """--advantage a: the target of Q(s, u, a) loses a * (max Qbar(s, u, .) - Qbar(s, u, a));
    the greedy action's target is the plain one."""

    class Table(torch.nn.Module):  # Q(s, u, a) looked up per observation row
        def __init__(self, q):
            super().__init__()
            self.q = torch.nn.Parameter(q)

        def forward(self, obs):
            return self.q[obs[:, 0]]

    trm = TensorRM(A2)
    q = torch.zeros(2, trm.n_states, 5)
    q[0, :, 1] = 0.5  # at s = 0 action 1 is greedy with a gap of 0.5
    td = TensorDict({"observation": torch.tensor([[0, 0], [0, 0]]),
                     "action": torch.tensor([1, 3]), "label": torch.tensor([0, 0]),
                     "terminated": torch.tensor([True, True]),  # target 0 before the gap
                     "next": {"observation": torch.tensor([[1, 0], [1, 0]])}}, batch_size=[2])
    losses = {}
    for adv in (0.0, 0.8):
        loss = QRMLoss(Table(q.clone()), trm, gamma=0.9, advantage=adv, loss="l2")
        losses[adv] = float(loss(td)["loss"].detach())
    # plain: errors 0.5 (greedy, target 0) and 0 (action 3); advantage 0.8: action 3's
    # target is 0 - 0.8 * 0.5 = -0.4, the greedy one's stays 0
    assert losses[0.0] == pytest.approx(0.5 ** 2 / 2)
    assert losses[0.8] == pytest.approx((0.5 ** 2 + 0.4 ** 2) / 2)
