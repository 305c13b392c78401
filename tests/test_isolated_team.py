"""All agents' isolated envs stepped as one batch (deeprm.envs.isolated_team) and their RMs
tracked in one op (deeprm.envs.team_tracker) give what N separate IsolatedGridEnvs wrapped
in RewardMachineTransforms give."""

from __future__ import annotations

import pytest
import torch
from torchrl.envs import TransformedEnv

from deeprm.envs.isolated_env import IsolatedGridEnv
from deeprm.envs.isolated_team import IsolatedTeam
from deeprm.envs.named import get_map
from deeprm.envs.rm_transform import RewardMachineTransform
from deeprm.envs.team_tracker import TeamRMTracker
from deeprm.rm import RewardMachine
from deeprm.rm.library import task_rms


@pytest.mark.parametrize("task", ["rendezvous", "three-buttons"])
@pytest.mark.parametrize("sync_prob", [0.0, 1.0])
def test_the_team_of_isolated_envs_steps_as_separate_envs(task, sync_prob):
    """Without slip and with a sure or impossible teammate coin the dynamics are
    deterministic, so both sides see the same trajectories for the same actions."""
    m = get_map(task)
    b, steps = 3, 120
    rms = task_rms(task, m.n_agents)[1]
    team = IsolatedTeam(m, b, slip=0.0, sync_prob=sync_prob, labelling="physical",
                        max_steps=50)
    tracker = TeamRMTracker(rms, team.propositions, b)
    singles = []
    for i, rm in enumerate(rms):
        env = TransformedEnv(IsolatedGridEnv(m, i, batch_size=b, slip=0.0, sync_prob=sync_prob,
                                             labelling="physical", max_steps=50),
                             RewardMachineTransform(rm))
        singles.append([env, env.reset()])
    gen = torch.Generator().manual_seed(0)
    for _ in range(steps):
        action = torch.randint(0, 5, (m.n_agents, b), generator=gen)
        out = team.step(action)
        u_next, _ = tracker.step(tracker.with_done(out.label, out.terminated))
        ended = out.terminated | out.truncated
        for i, (env, td) in enumerate(singles):
            td["action"] = action[i]
            nxt = env.step(td)["next"]
            assert torch.equal(nxt["observation"], out.observation[i])
            assert torch.equal(nxt["label"], out.label[i])
            assert torch.equal(nxt["cf_label"], out.cf_label[i])
            assert torch.equal(nxt["subtask_done"][:, 0], out.terminated[i])
            assert torch.equal(nxt["truncated"][:, 0], out.truncated[i])
            assert torch.equal(nxt["rm_state"], u_next[i])
            tr = env.transform
            for e in range(b):
                assert tr.trace(e) == tracker.trace(i, e)
            singles[i][1] = env.reset(nxt.set("_reset", ended[i][:, None])) \
                if ended[i].any() else nxt
        team.reset(ended)
        tracker.reset(ended)


def test_the_tracker_keeps_long_traces_and_survives_a_checkpoint():
    """Traces longer than the first capacity grow it; ``state``/``load_state`` restore the
    traces and states; ``set_rm`` of one agent recomputes that agent's envs only."""
    rms = task_rms("three-buttons", 3)[1]
    props = [rm.propositions for rm in rms]
    tracker = TeamRMTracker(rms, props, 2)
    gen = torch.Generator().manual_seed(0)
    for _ in range(70):
        label = torch.stack([torch.randint(0, 1 << len(p), (2,), generator=gen)
                             for p in props])
        tracker.step(label)
    longest = max(len(tracker.trace(i, e)) for i in range(3) for e in range(2))
    assert longest > 16  # past the initial capacity
    copy = TeamRMTracker(rms, props, 2)
    copy.load_state(tracker.state())
    assert all(copy.trace(i, e) == tracker.trace(i, e) for i in range(3) for e in range(2))
    assert torch.equal(copy.u, tracker.u)
    before = tracker.u.clone()
    tracker.set_rm(1, rms[1])  # the same RM: every state recomputed from the traces
    assert torch.equal(tracker.u, before)
    tracker.set_rm(1, RewardMachine.trivial(props[1]))
    assert tracker.u[1].tolist() == [0, 0] and torch.equal(tracker.u[[0, 2]], before[[0, 2]])
