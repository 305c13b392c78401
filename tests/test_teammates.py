"""Counterfactual teammate labels: same RM step as the observed label in the true RM state."""

from __future__ import annotations

import pytest
import torch

from deeprm.envs.isolated_env import IsolatedGridEnv
from deeprm.envs.named import get_map
from deeprm.rm.library import task_rms
from deeprm.rm.tensor import TensorRM

CASES = [("three-buttons", 0), ("three-buttons", 1), ("three-buttons", 2), ("rendezvous", 0),
         ("rendezvous", 1)]


@pytest.mark.parametrize("labelling", ["gated", "physical"])
@pytest.mark.parametrize(("task", "agent"), CASES)
def test_true_rm_state_steps_alike_on_observed_and_counterfactual_labels(task, agent,
                                                                         labelling):
    m = get_map(task)
    rm = TensorRM(task_rms(task, m.n_agents)[1][agent])
    env = IsolatedGridEnv(m, agent, batch_size=64, labelling=labelling, seed=agent)
    gen = torch.Generator().manual_seed(1)
    td = env.reset()
    u = torch.full((64,), rm.u0)
    differ = 0
    for _ in range(400):
        td["action"] = torch.randint(0, 5, (64,), generator=gen)
        td, nxt = env.step_and_maybe_reset(td)
        step = td["next"]
        seen, _ = rm.step(u, step["label"])
        cf, _ = rm.step(u, step["cf_label"])
        assert torch.equal(seen, cf)
        differ += int((step["label"] != step["cf_label"]).sum())
        u = torch.where(step["done"].reshape(-1), torch.full_like(u, rm.u0), seen)
        td = nxt
    if task == "three-buttons":  # the coin also speaks where the hidden progress forbids it
        assert differ > 0


def test_counterfactual_label_lets_a1_expect_red_anywhere():
    m = get_map("three-buttons")
    env = IsolatedGridEnv(m, 0, batch_size=256, labelling="physical", seed=0)
    td = env.reset()
    td["action"] = torch.full((256,), 4)  # wait at the start: yellow is never pressed
    step = env.step(td)["next"]
    br = 1 << env.propositions.index("br")
    assert not (step["label"] & br).any()
    rate = ((step["cf_label"] & br) != 0).float().mean()
    assert 0.2 < float(rate) < 0.4  # sync_prob 0.3


@pytest.mark.parametrize(("task", "agent"), CASES)
def test_gathered_counterfactual_labels_match_the_teammates_rule(task, agent):
    """The env gathers ``cf_label`` from a table compiled per (state, action, slip, coin)
    row; it must be what ``TeammateEvents.counterfactual`` gives on the same noise."""
    m = get_map(task)
    env = IsolatedGridEnv(m, agent, batch_size=128, labelling="physical", seed=5)
    c, gen = env.compiled, torch.Generator().manual_seed(2)
    td = env.reset()
    for _ in range(200):
        td["action"] = torch.randint(0, 5, (128,), generator=gen)
        noise = env.rng.get_state()
        u = torch.rand(2, 128, generator=env.rng)
        env.rng.set_state(noise)  # the env's step draws the same uniforms
        s2, label, _ = c.step(td["state"], td["action"], u[0], u[1])
        want = env.teammates.counterfactual(label, c.cell(td["state"]), c.cell(s2),
                                            u[1] < c.sync_prob)
        td, nxt = env.step_and_maybe_reset(td)
        assert torch.equal(td["next", "state"], s2)
        assert torch.equal(td["next", "cf_label"], want)
        td = nxt
