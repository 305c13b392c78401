"""``python -m deeprm.demo`` (``make demo``): a short tour of the foundation on ThreeButtons.

1. the map and the oracle's optimum;
2. the fastest scripted team episode: each step's positions, team label, the global RM's
   state (sequential mode, as the original) and each agent's local RM state, fed the team
   label restricted to the agent's own propositions;
3. a random team episode with slips (the label trace: what an RM learner would see);
4. agent A2 alone in its isolated env, teammates simulated (p = 0.3), random actions.
"""

from __future__ import annotations

import argparse
from collections.abc import Iterable
from typing import TYPE_CHECKING

import torch
from torchrl.envs import TransformedEnv

from deeprm.envs.isolated_env import IsolatedGridEnv
from deeprm.envs.named import get_map
from deeprm.envs.oracle import optimal_steps
from deeprm.envs.play import SCRIPTS, load_actions, play
from deeprm.envs.render import draw_map
from deeprm.envs.rm_transform import RewardMachineTransform
from deeprm.envs.team_env import TeamGridEnv
from deeprm.rm import bits_to_label, task_rms
from deeprm.tasks import local_propositions

if TYPE_CHECKING:
    from tensordict import TensorDictBase

    from deeprm.envs.layout import GridMap
    from deeprm.rm import RewardMachine

SCRIPT = SCRIPTS / "three-buttons-17.actions"


def _fmt(label: Iterable[str]) -> str:
    return "{" + ", ".join(sorted(label)) + "}"


def scripted_episode(m: GridMap, global_rm: RewardMachine,
                     local_rms: list[RewardMachine]) -> None:
    steps = play(m, load_actions(SCRIPT, 3), slip=0.0)
    u, us = global_rm.u0, [rm.u0 for rm in local_rms]
    print(f"{'t':>3}  {'A1':>7} {'A2':>7} {'A3':>7}  {'label':<10} global  local RMs (A1 A2 A3)")
    for s in steps:
        u, _ = global_rm.step(u, s.label, sequential=True)
        props = [set(local_propositions("three-buttons", 3, i)) for i in range(3)]
        us = [rm.step(v, set(s.label) & p)[0] for rm, v, p in zip(local_rms, us, props,
                                                                    strict=True)]
        pos = " ".join(f"({r},{c})".rjust(7) for r, c in s.positions)
        print(f"{s.t:>3}  {pos}  {_fmt(s.label):<10} {u:<7} {' '.join(us)}")
    print(f"team reward 1 at step {steps[-1].t}; global RM in {u} "
          f"({'final' if u == global_rm.uA else 'not final'})\n")


def random_episode(env: TeamGridEnv, rm: RewardMachine, seed: int,
                   steps: int, sequential: bool) -> tuple[TensorDictBase, str]:
    """A random-action episode of ``env``; its events, each with the RM state it leads to."""
    env.set_seed(seed)
    torch.manual_seed(seed)
    roll = env.rollout(steps)
    u, events = rm.u0, []
    for t, bits in enumerate(roll["next", "label"][0].tolist(), start=1):
        if bits:
            label = bits_to_label(bits, env.propositions)
            u, _ = rm.step(u, label, sequential=sequential)
            events.append(f"t={t} {_fmt(label)} -> {u}")
    return roll, "  " + ("\n  ".join(events) if events else "(no event)")


def random_team_episode(m: GridMap, global_rm: RewardMachine, seed: int, steps: int) -> None:
    roll, events = random_episode(TeamGridEnv(m, 1), global_rm, seed, steps, sequential=True)
    print(f"random team episode ({roll.shape[-1]} steps, slip 0.02, seed {seed}; random walks "
          f"rarely get far):\n{events}\n")


def isolated_episode(m: GridMap, local_rm: RewardMachine, seed: int, steps: int) -> None:
    """A2 alone, its RM tracked by :class:`RewardMachineTransform` (the training path)."""
    env = TransformedEnv(IsolatedGridEnv(m, 1, 1), RewardMachineTransform(local_rm))
    env.set_seed(seed)
    torch.manual_seed(seed)
    roll = env.rollout(steps)
    props = env.base_env.propositions
    events = [f"t={t} {_fmt(bits_to_label(bits, props))} -> {local_rm.states[u]}"
              for t, (bits, u) in enumerate(zip(roll["next", "label"][0].tolist(),
                                                roll["next", "rm_state"][0].tolist(),
                                                strict=True), start=1) if bits]
    done = bool(roll["next", "subtask_done"][0, -1])
    reward = float(roll["next", "reward"].sum())
    print(f"A2 alone, teammates simulated ({roll.shape[-1]} steps, seed {seed}, "
          f"sub-task {'done' if done else 'not done'}, RM reward {reward:g}); "
          f"propositions {props}:")
    print("  " + ("\n  ".join(events) if events else "(no event)"))


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--steps", type=int, default=300)
    args = ap.parse_args(argv)
    m = get_map("three-buttons")
    global_rm, local_rms = task_rms("three-buttons", 3)
    print(draw_map(m))
    print(f"fewest team steps without slips (oracle): {optimal_steps(m, 'structured')}\n")
    scripted_episode(m, global_rm, local_rms)
    random_team_episode(m, global_rm, args.seed, args.steps)
    isolated_episode(m, local_rms[1], args.seed, args.steps)


if __name__ == "__main__":
    main()
