"""n-step QRM (``--n-step``): relabelled n-step targets and the replay's n-step window;
advantage learning (``--advantage``)."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict

from deeprm.config import Config
from deeprm.modules.qrm import qrm_targets, qrm_targets_n
from deeprm.rm import RewardMachine
from deeprm.rm.library import task_rms
from deeprm.rm.tensor import TensorRM, bits_to_label
from deeprm.training.initial import no_rm
from deeprm.training.qlearners import DeepQ

A2 = task_rms("three-buttons", 3)[1][1]  # u0 -by-> u1 -bg-> u2 -a2br-> u3 -br-> uA, back edge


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


def test_advantage_learning_lowers_only_non_greedy_targets():
    """--advantage a: the target of Q(s, u, a) loses a * (max Qbar(s, u, .) - Qbar(s, u, a));
    the greedy action's target is the plain one."""
    from deeprm.modules.qrm import QRMLoss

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
