"""RewardMachineTransform: the RM as a TorchRL transform over any env that labels its steps.

Checked against the pure RewardMachine (delta_u, delta_r, traverse) on random rollouts of
the paper's isolated envs and of a user's own EnvBase; set_rm recomputes running states
from the traces; uA terminates and flags counterexamples; ``done`` is the env's own flag.
"""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Categorical, Composite, Unbounded
from torchrl.envs import EnvBase, TransformedEnv
from torchrl.envs.utils import check_env_specs

from deeprm.envs import RewardMachineTransform
from deeprm.envs.isolated_env import IsolatedGridEnv
from deeprm.rm import RewardMachine, RMError, loads
from deeprm.rm.library import task_rms
from deeprm.rm.tensor import bits_to_label


def _labels(td: TensorDictBase, props) -> list[list[frozenset[str]]]:
    """Per env, the labels of a ``[B, T]`` rollout."""
    bits = td["next", "label"].tolist()
    return [[bits_to_label(b, props) for b in row] for row in bits]


def _check_against_pure_rm(td, rm, props):
    """rm_state, reward and termination of a rollout without resets, step by step, against
    RewardMachine.delta_u / delta_r."""
    for env, labels in enumerate(_labels(td, props)):
        u = rm.u0
        for t, label in enumerate(labels):
            assert td["rm_state"][env, t] == rm.index(u)
            nxt = rm.delta_u(u, label)
            assert td["next", "rm_state"][env, t] == rm.index(nxt)
            assert td["next", "reward"][env, t, 0] == rm.delta_r(u, nxt)
            if nxt == rm.uA:
                assert td["next", "terminated"][env, t, 0]
            if td["next", "done"][env, t, 0]:
                break  # the env resets: the rest is another episode
            u = nxt


@pytest.mark.parametrize(("task", "agent"), [("rendezvous", 0), ("three-buttons", 1),
                                             ("three-buttons", 2)])
def test_provided_rms_track_like_the_pure_rm_and_reward_like_the_env(task, agent, request):
    gridmap = request.getfixturevalue({"rendezvous": "rendezvous2",
                                       "three-buttons": "three_buttons"}[task])
    rm = task_rms(task, gridmap.n_agents)[1][agent]
    env = TransformedEnv(IsolatedGridEnv(gridmap, agent, batch_size=16, seed=1,
                                         max_steps=2000), RewardMachineTransform(rm))
    check_env_specs(env)
    torch.manual_seed(0)
    td = env.rollout(2000 if task == "rendezvous" else 400, break_when_any_done=False)
    _check_against_pure_rm(td, rm, env.base_env.propositions)
    # the paper's RMs reward exactly the env's sub-task: the RM reward is the env's reward
    assert torch.equal(td["next", "reward"], td["next", "env_reward"])
    assert td["next", "reward"].sum() > 0
    assert not td["next", "rm_counterexample"].any()


def test_reaching_ua_early_terminates_and_flags_a_counterexample(rendezvous2):
    rm = loads("propositions: r1\nstates: u0 uA\ninitial: u0\nfinal: uA\nu0 -> uA : r1\n")
    env = TransformedEnv(IsolatedGridEnv(rendezvous2, 0, batch_size=16, seed=0,
                                         max_steps=400), RewardMachineTransform(rm))
    torch.manual_seed(1)
    td = env.rollout(400, break_when_any_done=False)
    entered = td["next", "rm_state"] == rm.index("uA")
    flagged = td["next", "rm_counterexample"][..., 0]
    assert entered.any()
    assert torch.equal(flagged, entered & ~td["next", "env_reward"][..., 0].bool()
                       & (td["rm_state"] != rm.index("uA")))
    assert td["next", "terminated"][..., 0][flagged].all()


def test_set_rm_recomputes_running_states_from_the_traces(three_buttons):
    rm = task_rms("three-buttons", 3)[1][2]
    t = RewardMachineTransform(RewardMachine.trivial(rm.propositions))
    env = TransformedEnv(IsolatedGridEnv(three_buttons, 2, batch_size=6, seed=3,
                                         max_steps=10_000), t)
    torch.manual_seed(2)
    env.rollout(300, break_when_any_done=False)
    assert (t.rm_state == 0).all()  # the trivial RM never moves
    t.set_rm(rm)
    for env_index in range(6):
        trace = t.trace(env_index)
        assert t.rm_state[env_index] == rm.index(rm.traverse(trace)[-1])
    assert (t.rm_state > 0).any()  # some traces moved the new RM


def test_partial_resets_restart_u0_and_the_trace(rendezvous2):
    rm = task_rms("rendezvous", 2)[1][0]
    t = RewardMachineTransform(rm)
    env = TransformedEnv(IsolatedGridEnv(rendezvous2, 0, batch_size=4, seed=0, max_steps=25),
                         t)
    td = env.reset()
    torch.manual_seed(3)
    resets = 0
    for _ in range(200):
        td = env.rand_action(td)
        out, td = env.step_and_maybe_reset(td)
        ended = out["next", "done"][:, 0]
        resets += int(ended.sum())
        assert (td["rm_state"][ended] == rm.index(rm.u0)).all()
        assert all(t.trace(i) == () for i in ended.nonzero()[:, 0].tolist())
        for i in range(4):
            assert t.rm_state[i] == rm.index(rm.traverse(t.trace(i))[-1])
    assert resets > 0


def test_errors_name_the_problem(rendezvous2):
    rm = loads("propositions: zz\nstates: u0 uA\ninitial: u0\nfinal: uA\nu0 -> uA : zz\n")
    env = TransformedEnv(IsolatedGridEnv(rendezvous2, 0, batch_size=2),
                         RewardMachineTransform(rm))
    with pytest.raises(RMError, match="proposition.s. zz are not among the env's"):
        env.reset()
    with pytest.raises(RMError, match="no `propositions` attribute"):
        TransformedEnv(Corridor(), RewardMachineTransform(rm)).reset()


# -- a user's own env: the README's example --------------------------------------------------
class Corridor(EnvBase):
    """Cells 0..4 of a corridor: a key at cell 1 ("key"), a door at cell 4 ("door"); the
    env's own task is done at the door. Labels are bitmasks over ("key", "door")."""

    def __init__(self, batch: int = 4) -> None:
        super().__init__(batch_size=torch.Size([batch]))
        b = self.batch_size
        self.pos = torch.zeros(b, dtype=torch.long)
        self.observation_spec = Composite(pos=Unbounded(b, dtype=torch.long),
                                          label=Unbounded(b, dtype=torch.long), shape=b)
        self.action_spec = Categorical(2, b)  # 0: left, 1: right
        self.reward_spec = Unbounded((*b, 1))

    def _reset(self, td: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        b = self.batch_size
        reset = td.get("_reset", None) if td is not None else None
        self.pos = torch.where(reset.reshape(b), 0, self.pos) if reset is not None \
            else torch.zeros(b, dtype=torch.long)
        return TensorDict({"pos": self.pos.clone(), "label": torch.zeros(b, dtype=torch.long),
                           "done": torch.zeros((*b, 1), dtype=torch.bool),
                           "terminated": torch.zeros((*b, 1), dtype=torch.bool)}, b)

    def _step(self, td: TensorDictBase) -> TensorDictBase:
        self.pos = pos = (self.pos + 2 * td["action"] - 1).clamp(0, 4)
        label = (pos == 1).long() | ((pos == 4).long() << 1)
        done = (pos == 4)[:, None]
        return TensorDict({"pos": pos.clone(), "label": label, "reward": done.float(),
                           "done": done, "terminated": done}, self.batch_size)

    def _set_seed(self, seed: int | None) -> None:
        torch.manual_seed(seed)


KEY_THEN_DOOR = """\
propositions: key door
states: u0 u1 uA
initial: u0
final: uA
u0 -> u1 : key
u1 -> uA : door
"""


def test_a_users_own_env_with_an_rm_file(tmp_path):
    path = tmp_path / "key-door.txt"
    path.write_text(KEY_THEN_DOOR)
    from deeprm.rm import load

    rm = load(path)
    env = TransformedEnv(Corridor(), RewardMachineTransform(rm, propositions=["key", "door"]))
    check_env_specs(env)
    torch.manual_seed(4)
    td = env.rollout(60, break_when_any_done=False)
    assert td["next", "reward"].sum() > 0  # uA is entered on the door after the key...
    # ... which every path to the door passes: the RM reward is the env's
    assert torch.equal(td["next", "reward"], td["next", "env_reward"])


def test_the_no_rm_baseline_is_an_ordinary_rm_over_done(three_buttons):
    none = loads("propositions: done\nstates: u0 uA\ninitial: u0\nfinal: uA\n"
                 "u0 -> uA : done\n")
    t = RewardMachineTransform(none)
    env = TransformedEnv(IsolatedGridEnv(three_buttons, 1, batch_size=16, seed=5,
                                         max_steps=400), t)
    assert t.alphabet[-1] == "done" and "done" not in env.base_env.propositions
    torch.manual_seed(5)
    td = env.rollout(400, break_when_any_done=False)
    assert td["next", "reward"].sum() > 0
    assert torch.equal(td["next", "reward"], td["next", "env_reward"])


def test_tracking_only_leaves_the_envs_reward_and_end(rendezvous2):
    """``rewards=False, terminates=False`` (as in the team evaluation): the RM is tracked,
    the env's reward and termination are its own."""
    rm = loads("propositions: r1\nstates: u0 uA\ninitial: u0\nfinal: uA\nu0 -> uA : r1\n")
    plain = IsolatedGridEnv(rendezvous2, 0, batch_size=8, seed=2, max_steps=300)
    env = TransformedEnv(IsolatedGridEnv(rendezvous2, 0, batch_size=8, seed=2, max_steps=300),
                         RewardMachineTransform(rm, rewards=False, terminates=False))
    check_env_specs(env)
    check_env_specs(plain)  # (each check steps its env: the two stay in step)
    torch.manual_seed(6)
    td = env.rollout(300, break_when_any_done=False)
    torch.manual_seed(6)
    ref = plain.rollout(300, break_when_any_done=False)
    assert (td["next", "rm_state"] == rm.index("uA")).any()  # uA reached, tracked...
    for key in ("reward", "terminated", "done"):  # ... and nothing of the env's changed
        assert torch.equal(td["next", key], ref["next", key])
    assert "env_reward" not in td["next"]
