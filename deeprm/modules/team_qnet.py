"""The team's Q-networks as one module with an agent axis: one forward for all N agents.

Every parameter of :class:`~deeprm.modules.qnet.PerStateQNet` / ``HeadsQNet`` gets a
leading agent axis ``N``, and the RM-state axis is padded to the team's capacity ``U``
(the largest RM any agent has had): ``forward(obs [N, B, 2]) -> Q [N, B, U, A]``, where
agent i's slice is exactly what its own network gives for its ``|U_i|`` states (the other
entries are padding, masked out of every loss by ``TeamRM.valid``). Embedding lookups are
one ``index_select`` over the flattened tables and the layers batched matmuls over
``N x U`` (per-state) or ``N`` (heads) small matrices, so the cost of a forward does not
grow with the number of Python calls the team would otherwise make.

Agents stay independent learners: no parameter is shared, so the gradient of a sum of
per-agent losses with respect to agent i's slice is agent i's own gradient.
:meth:`load_agent` writes a freshly built single-agent network into one slice (the
paper's InitializeQ for one agent after its relearn), :meth:`grown` pads to a larger
capacity.
"""

from __future__ import annotations

import torch
from torch import nn

from deeprm.modules.qnet import HeadsQNet, PerStateQNet


class TeamQNet(nn.Module):
    """N agents' Q-networks of one ``kind`` (``"per-state"`` or ``"heads"``)."""

    def __init__(self, kind: str, n_agents: int, height: int, width: int, capacity: int,
                 n_actions: int, hidden: int = 64, embed: int = 32) -> None:
        super().__init__()
        if kind not in ("per-state", "heads"):
            raise ValueError(f"unknown Q-network {kind!r}; choose per-state or heads")
        self.kind, self.n_agents, self.capacity = kind, int(n_agents), int(capacity)
        self.hw, self.n_actions, self.hidden, self.embed = (height, width), n_actions, hidden, embed
        n, u, e, h, a = self.n_agents, self.capacity, embed, hidden, n_actions
        lead = (n, u) if kind == "per-state" else (n,)
        out = a if kind == "per-state" else u * a

        def zeros(*shape: int) -> nn.Parameter:
            return nn.Parameter(torch.zeros(*shape))

        self.row, self.col = zeros(*lead, height, e), zeros(*lead, width, e)
        self.w1, self.b1 = zeros(*lead, 2 * e, h), zeros(*lead, 1, h)
        self.w2, self.b2 = zeros(*lead, h, out), zeros(*lead, 1, out)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """``obs [N, B, 2]`` (row, col) long -> ``Q [N, B, U, A]``.

        The first layer acts on ``relu([row_emb(r), col_emb(c)])``, a function of the row
        and of the column separately: ``relu(row_emb) @ w1_top`` and ``relu(col_emb) @
        w1_bottom`` are computed once per row and column of the map (``(H + W) e h`` per
        net) and gathered per sample, instead of ``2 e h`` per sample and RM state. The same
        function as the single-agent networks', for a fraction of the arithmetic."""
        n, b = obs.shape[:2]
        (height, width), e = self.hw, self.embed
        m = self.row.shape[:-2].numel()  # nets: N x U (per-state) or N (heads)
        w1 = self.w1.reshape(m, 2 * e, -1)
        rows_h = torch.bmm(torch.relu(self.row.reshape(m, height, e)), w1[:, :e])  # [m, H, h]
        cols_h = torch.bmm(torch.relu(self.col.reshape(m, width, e)), w1[:, e:])  # [m, W, h]
        slabs = torch.arange(m, device=obs.device).reshape(n, -1, 1)  # [N, U or 1, 1]
        rows = (slabs * height + obs[:, None, :, 0]).reshape(-1)
        cols = (slabs * width + obs[:, None, :, 1]).reshape(-1)
        hidden = self.hidden
        pre = (rows_h.reshape(-1, hidden).index_select(0, rows)
               + cols_h.reshape(-1, hidden).index_select(0, cols)).reshape(m, b, hidden)
        hid = torch.relu(pre + self.b1.reshape(m, 1, hidden))
        q = torch.baddbmm(self.b2.reshape(m, 1, -1), hid, self.w2.reshape(m, hidden, -1))
        if self.kind == "per-state":  # [N U, B, A]
            return q.reshape(n, self.capacity, b, self.n_actions).transpose(1, 2)
        return q.reshape(n, b, self.capacity, self.n_actions)  # from [N, B, U A]

    @torch.no_grad()
    def load_agent(self, i: int, net: PerStateQNet | HeadsQNet,
                   survivors: dict[int, int] | None = None) -> None:
        """Write a single-agent network's parameters into agent ``i``'s slice (padding
        entries beyond its state count: zeros). ``survivors[new_u] = old_u`` (warm start,
        as :func:`~deeprm.modules.qnet.transfer`): keep the slice's shared torso and the
        parameters of the RM states that survive."""
        old = None if survivors is None else {n: p[i].clone() for n, p in self.named_parameters()}
        self._load(i, net)
        if old is None:
            return
        a = self.n_actions
        for name, p in self.named_parameters():
            if self.kind == "heads" and name not in ("w2", "b2"):
                p[i] = old[name]  # the shared torso
                continue
            for nu, ou in survivors.items():
                if self.kind == "per-state":
                    p[i, nu] = old[name][ou]
                else:
                    p[i, :, nu * a:(nu + 1) * a] = old[name][:, ou * a:(ou + 1) * a]

    def _load(self, i: int, net: PerStateQNet | HeadsQNet) -> None:
        k = net.n_states
        if k > self.capacity:
            raise ValueError(f"a {k}-state network does not fit a capacity of {self.capacity}")
        for p in self.parameters():
            p[i] = 0
        if self.kind == "per-state":
            if not isinstance(net, PerStateQNet):
                raise ValueError("load_agent: a per-state team needs a PerStateQNet")
            for name in ("row", "col", "w1", "b1", "w2", "b2"):
                getattr(self, name)[i, :k] = getattr(net, name)
            return
        if not isinstance(net, HeadsQNet):
            raise ValueError("load_agent: a heads team needs a HeadsQNet")
        self.row[i], self.col[i] = net.row.weight, net.col.weight
        lin = net.torso[1]
        self.w1[i], self.b1[i, 0] = lin.weight.T, lin.bias
        self.w2[i, :, : k * self.n_actions] = net.heads.weight.T
        self.b2[i, 0, : k * self.n_actions] = net.heads.bias

    @torch.no_grad()
    def grown(self, capacity: int) -> TeamQNet:
        """A copy padded to ``capacity`` RM states (the new entries zero)."""
        new = TeamQNet(self.kind, self.n_agents, *self.hw, capacity, self.n_actions,
                       self.hidden, self.embed).to(self.row.device)
        for p, old in zip(new.parameters(), self.parameters(), strict=True):
            copy_leading(p, old)
        return new


def copy_leading(new: torch.Tensor, old: torch.Tensor) -> None:
    """Copy ``old`` into the leading corner of the larger ``new`` (a grown parameter or
    optimizer state: the state axis is padded at its end)."""
    new[tuple(slice(0, s) for s in old.shape)] = old
