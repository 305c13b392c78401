"""Adam and gradient-norm clipping for parameters with a leading agent axis, per agent.

``torch.optim.Adam`` keeps one step count per parameter tensor, so N agents stacked into
one tensor would share their bias correction: an agent whose Q-function was just reset
(InitializeQ after its relearn) would take its first steps as if it had taken thousands,
about sqrt(1 - beta2) / (1 - beta1) ~ 3x too large. :class:`BatchedAdam` keeps a step
count per agent and otherwise does what ``torch.optim.Adam`` does (its default,
non-amsgrad update), so agent i's parameters follow exactly the trajectory of a separate
``Adam`` over agent i's network; :func:`clip_grad_norm_per_agent` is
``torch.nn.utils.clip_grad_norm_`` on each agent's gradients separately.
"""

from __future__ import annotations

from collections.abc import Iterable

import torch

from deeprm.modules.team_qnet import copy_leading


def _per_agent(v: torch.Tensor, like: torch.Tensor) -> torch.Tensor:
    """An ``[N]`` vector shaped to broadcast over ``like [N, ...]``."""
    return v.reshape(-1, *([1] * (like.dim() - 1)))


@torch.no_grad()
def clip_grad_norm_per_agent(params: Iterable[torch.Tensor], max_norm: float,
                             n_agents: int) -> torch.Tensor:
    """Scale each agent's gradients so that their joint 2-norm is at most ``max_norm``;
    returns the ``[N]`` norms before clipping (as ``clip_grad_norm_``, eps 1e-6)."""
    grads = [p.grad for p in params if p.grad is not None]
    if not grads:
        return torch.zeros(n_agents)
    sq = torch.stack([g.reshape(n_agents, -1).pow(2).sum(1) for g in grads]).sum(0)
    norm = sq.sqrt()
    coef = (max_norm / (norm + 1e-6)).clamp(max=1.0)
    for g in grads:
        g.mul_(_per_agent(coef, g))
    return norm


class BatchedAdam:
    """Adam over parameters ``[N, ...]`` with one step count per agent (module docstring)."""

    def __init__(self, params: Iterable[torch.nn.Parameter], n_agents: int, lr: float = 1e-3,
                 betas: tuple[float, float] = (0.9, 0.999), eps: float = 1e-8) -> None:
        self.params = list(params)
        self.n_agents, self.lr, self.betas, self.eps = int(n_agents), float(lr), betas, eps
        self.exp_avg = [torch.zeros_like(p) for p in self.params]
        self.exp_avg_sq = [torch.zeros_like(p) for p in self.params]
        device = self.params[0].device if self.params else None
        self.steps = torch.zeros(self.n_agents, dtype=torch.float64, device=device)

    def zero_grad(self) -> None:
        for p in self.params:
            p.grad = None

    @torch.no_grad()
    def step(self) -> None:
        b1, b2 = self.betas
        params = [p for p in self.params if p.grad is not None]
        grads = [p.grad for p in params]
        keep = [p.grad is not None for p in self.params]
        m = [t for t, k in zip(self.exp_avg, keep, strict=True) if k]
        v = [t for t, k in zip(self.exp_avg_sq, keep, strict=True) if k]
        self.steps += 1
        torch._foreach_lerp_(m, grads, 1 - b1)
        torch._foreach_mul_(v, b2)
        torch._foreach_addcmul_(v, grads, grads, 1 - b2)
        step_size = (self.lr / (1 - b1 ** self.steps)).to(torch.float32)
        bc2_sqrt = (1 - b2 ** self.steps).sqrt().to(torch.float32)
        denom = torch._foreach_sqrt(v)
        torch._foreach_div_(denom, [_per_agent(bc2_sqrt, t) for t in v])
        torch._foreach_add_(denom, self.eps)
        update = torch._foreach_mul(m, [_per_agent(step_size, t) for t in m])
        torch._foreach_addcdiv_(params, update, denom, value=-1.0)

    @torch.no_grad()
    def reset_agent(self, i: int) -> None:
        """Agent ``i`` starts afresh (its network was just re-initialised)."""
        for t in (*self.exp_avg, *self.exp_avg_sq):
            t[i] = 0
        self.steps[i] = 0

    def grown(self, params: Iterable[torch.nn.Parameter]) -> BatchedAdam:
        """This optimizer's state, carried over to the grown parameters ``params``."""
        new = BatchedAdam(params, self.n_agents, self.lr, self.betas, self.eps)
        for dst, src in zip((*new.exp_avg, *new.exp_avg_sq), (*self.exp_avg, *self.exp_avg_sq),
                            strict=True):
            copy_leading(dst, src)
        new.steps = self.steps.clone()
        return new

    def state_dict(self) -> dict:
        return {"exp_avg": [t.clone() for t in self.exp_avg],
                "exp_avg_sq": [t.clone() for t in self.exp_avg_sq], "steps": self.steps.clone()}

    def load_state_dict(self, state: dict) -> None:
        self.exp_avg = [t.clone() for t in state["exp_avg"]]
        self.exp_avg_sq = [t.clone() for t in state["exp_avg_sq"]]
        self.steps = state["steps"].clone()
