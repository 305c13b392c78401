"""Q-network designs on growing maps: parameters and time per QRM gradient step.

    python benchmarks/qnet.py [--states 5] [--batch 128] [--repeats 200]

Compares, at 10x10, 25x25 and 50x50, with |U| RM states:
* heads      shared torso on row/col embeddings, one linear head per RM state (default)
* per-state  one small net per RM state, parameters stacked, batched matmuls
* area-1hot  the naive input: a one-hot over all H*W cells into the same torso

Times are per gradient step of the QRM loss (forward of online and target nets, backward,
Adam), single thread, best of 3 rounds; ratios are against ``heads`` in the same process.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import torch
from tensordict import TensorDict
from torch import nn

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from deeprm.modules.qnet import make_qnet  # noqa: E402
from deeprm.modules.qrm import QRMLoss  # noqa: E402
from deeprm.rm import RewardMachine  # noqa: E402
from deeprm.rm.tensor import TensorRM  # noqa: E402


class AreaOneHot(nn.Module):
    """Baseline: one-hot of the flat cell (H*W inputs), MLP torso, |U| x |A| heads."""

    def __init__(self, h: int, w: int, n_states: int, n_actions: int, hidden: int = 64):
        super().__init__()
        self.w, self.n, self.a = w, n_states, n_actions
        self.inp = nn.Linear(h * w, hidden)
        self.out = nn.Sequential(nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU(),
                                 nn.Linear(hidden, n_states * n_actions))
        self.cells = h * w

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        x = nn.functional.one_hot(obs[:, 0] * self.w + obs[:, 1], self.cells).float()
        return self.out(self.inp(x)).unflatten(-1, (self.n, self.a))


def chain_rm(n: int) -> RewardMachine:
    props = tuple(f"e{i}" for i in range(n - 1))
    states = tuple(f"u{i}" for i in range(n - 1)) + ("uA",)
    edges = [(states[i], states[i + 1], (props[i],)) for i in range(n - 1)]
    from deeprm.rm import Edge

    return RewardMachine(props, states, "u0", "uA", tuple(Edge(*e) for e in edges))


def time_step(net: nn.Module, rm: TensorRM, size: int, batch: int, repeats: int) -> float:
    loss = QRMLoss(net, rm)
    opt = torch.optim.Adam(net.parameters(), lr=1e-3)
    obs = torch.randint(0, size, (batch, 2))
    td = TensorDict({"observation": obs, "action": torch.randint(0, 5, (batch,)),
                     "label": torch.randint(0, 1 << len(rm.alphabet), (batch,)),
                     "terminated": torch.zeros(batch, dtype=torch.bool),
                     "next": {"observation": torch.randint(0, size, (batch, 2))}},
                    batch_size=[batch])
    best = float("inf")
    for _ in range(3):
        t0 = time.perf_counter()
        for _ in range(repeats):
            value = loss(td)["loss"]
            opt.zero_grad()
            value.backward()
            opt.step()
        best = min(best, (time.perf_counter() - t0) / repeats)
    return best


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--states", type=int, default=5)
    ap.add_argument("--batch", type=int, default=128)
    ap.add_argument("--repeats", type=int, default=200)
    a = ap.parse_args()
    torch.set_num_threads(1)
    torch.manual_seed(0)
    rm = TensorRM(chain_rm(a.states))
    print(f"|U| = {a.states}, batch {a.batch}, one thread; ms per QRM gradient step")
    print("| map | design | parameters | ms/step | vs heads |")
    print("|---|---|---|---|---|")
    for size in (10, 25, 50):
        base = None
        nets = {"heads": make_qnet("heads", size, size, a.states, 5),
                "per-state": make_qnet("per-state", size, size, a.states, 5),
                "area-1hot": AreaOneHot(size, size, a.states, 5)}
        for name, net in nets.items():
            ms = 1000 * time_step(net, rm, size, a.batch, a.repeats)
            base = base or ms
            params = sum(p.numel() for p in net.parameters())
            print(f"| {size}x{size} | {name} | {params:,} | {ms:.3f} | {ms / base:.2f}x |",
                  flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
