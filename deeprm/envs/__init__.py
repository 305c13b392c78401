"""The paper's grid tasks (maps, pure batched dynamics and labelling, TorchRL envs) and the
RM as a TorchRL transform for any env that labels its steps.

``from deeprm.envs import RewardMachineTransform`` loads TorchRL on first use only, so that
map checks (``deeprm.envs.named``) stay torch-free.
"""

from __future__ import annotations

__all__ = ["RewardMachineTransform"]


def __getattr__(name: str) -> object:
    if name == "RewardMachineTransform":
        from deeprm.envs.rm_transform import RewardMachineTransform

        return RewardMachineTransform
    raise AttributeError(f"module 'deeprm.envs' has no attribute {name!r}")
