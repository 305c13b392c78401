"""n-step transitions from a window of the last n steps' one-step transitions.

The window holds steps t..t+n-1, each a TensorDict of any batch shape with
``observation``, ``action``, ``label``, ``terminated``, ``done`` (the episode ended there)
and ``("next", "observation")``. The n-step transition from step t carries, for each env,
the labels up to its episode's end (the rest set to the empty label, which no RM edge
takes), ``steps`` = k how many, and the observation and termination after step t+k-1; QRM
relabels it from every RM state (:func:`deeprm.modules.qrm.nstep_relabel`).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import TensorDict


def nstep_transitions(window: Sequence[TensorDict]) -> TensorDict:
    """The n-step transitions (batch shape of one step, labels ``[..., n]``) from the
    oldest step of ``window``."""
    n, w = len(window), torch.stack(list(window))  # [n, *batch]
    done = w["done"]
    j = torch.arange(n, device=done.device).reshape(n, *([1] * (done.dim() - 1)))
    first_end = torch.where(done, j, n).min(0).values  # n: no end in the window
    steps = torch.clamp(first_end + 1, max=n)
    last = (steps - 1)[None]
    labels = torch.where(j < steps[None], w["label"], 0).movedim(0, -1).contiguous()
    first = w[0]
    nxt = w["next", "observation"]
    index = last.reshape(*last.shape, *([1] * (nxt.dim() - last.dim()))).expand(
        1, *nxt.shape[1:])
    return TensorDict({
        "observation": first["observation"], "action": first["action"],
        "label": labels, "steps": steps,
        "terminated": w["terminated"].gather(0, last)[0],
        "next": {"observation": nxt.gather(0, index)[0]},
    }, batch_size=first.batch_size)
