"""RM-conditioned Q-networks (deeprm.modules.qnet): a Q-function per RM state, trained and
transferred state by state."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict

from deeprm.modules.qnet import HeadsQNet, PerStateQNet, make_qnet, transfer
from deeprm.modules.qrm import QRMLoss
from deeprm.rm import RewardMachine
from deeprm.rm.tensor import TensorRM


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
