"""One agent's part of Algorithm 1 (paper, Sec. 3.2), batched over ``n_envs`` isolated envs.

Per step: act on Q(s, u_t, .), step the envs (wrapped in a
:class:`~deeprm.envs.rm_transform.RewardMachineTransform`, which extends each env's trace
with its label and moves the RM state u_{t+1} = delta_u(u_t, L)), and hand the transitions
to the Q-learner (which relabels them for every RM state). Then, with RM learning on
(``learn=True``):

* goal trace (the env says the sub-task is done): add it and its strict prefixes;
* counterexample (u_{t+1} = uA but the sub-task is not done): add it as incomplete;
* timeout (T steps): add it as incomplete.

Each case ends the episode. If the current RM misclassifies a new example (a goal trace it
does not accept, any counterexample), the RM is relearnt, once per step for all of the
step's new examples (``LearnRM`` grows the state count from the current one until an RM
fits). On a change the Q-functions are reset (``InitializeQ``) and every running env's RM
state is recomputed by traversing its trace under the new RM (``set_rm`` of the transform).

Traces are kept without their empty labels: every RM edge needs a positive literal, so empty
labels never move an RM (:func:`deeprm.induction.traces.strip_empty`).
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field

import torch
from tensordict import TensorDict
from torchrl.envs import TransformedEnv

from deeprm.config import Config
from deeprm.envs.isolated_env import IsolatedGridEnv
from deeprm.envs.layout import GridMap
from deeprm.envs.rm_transform import RewardMachineTransform
from deeprm.induction.inducer import learn_rm
from deeprm.induction.necessary import (
    derived_incomplete,
    events,
    necessary_events,
    with_necessary_events,
)
from deeprm.induction.traces import TraceSet
from deeprm.rm import RewardMachine
from deeprm.tasks import local_propositions, shared_propositions
from deeprm.training import faults
from deeprm.training.qlearners import epsilon, make_qlearner


@dataclass
class RMEvent:
    """An RM the agent switched to, the step (transitions) at which, and why."""

    step: int
    rm: RewardMachine
    seconds: float = 0.0
    examples: int = 0


@dataclass
class AgentStats:
    inducer_calls: int = 0
    inducer_seconds: float = 0.0
    inducer_failures: int = 0
    goal_episodes: int = 0
    episodes: int = 0
    history: list[RMEvent] = field(default_factory=list)


def necessary_candidates(mode: str, gridmap: GridMap, agent: int) -> frozenset[str] | None:
    """The events the necessary-events hypothesis may pick (None: hypothesis off)."""
    if mode == "off":
        return None
    n = gridmap.n_agents
    pick = shared_propositions if mode == "shared" else local_propositions
    return frozenset(pick(gridmap.task, n, agent))


class AgentRun:
    """Agent ``index`` (0-indexed): its isolated envs, traces, examples, RM and Q-learner."""

    def __init__(self, cfg: Config, gridmap: GridMap, index: int, rm: RewardMachine, *,
                 learn: bool, device: torch.device, seed: int) -> None:
        self.cfg, self.index, self.learn, self.device = cfg, index, learn, device
        self.base = IsolatedGridEnv(gridmap, index, batch_size=cfg.env.n_envs, device=device,
                                    max_steps=cfg.env.max_steps, slip=cfg.env.slip,
                                    sync_prob=cfg.env.sync_prob, labelling=cfg.env.labelling,
                                    seed=seed)
        self.tracker = RewardMachineTransform(rm)
        self.env = TransformedEnv(self.base, self.tracker)
        self.props = self.base.propositions
        self.examples = TraceSet(self.props)
        self.gen = torch.Generator(device=device).manual_seed(seed + 7919)
        self.rm, self.trm = rm, self.tracker.tensor_rm
        g = self.base.grid
        self.q = make_qlearner(cfg, g.height, g.width, self.trm, device)
        self.stats = AgentStats(history=[RMEvent(0, rm)])
        self.steps = 0
        # exploration clock: a learning agent explores fully until its first RM change
        # (its first goal trace: before it, no reward exists to exploit)
        self.explore_from: int | None = None if learn else 0
        self.td = self.env.reset()
        self.u = self.tracker.rm_state  # [n_envs] index of each env's RM state
        self._pending = False  # a running trace became a counterexample after a relearn
        self.unproven: int | None = None  # a state count LearnRM could not yet refute
        self._necessary: frozenset[str] | None = None  # events in every goal trace so far
        self._candidates = necessary_candidates(cfg.induction.necessary_events, gridmap, index)

    @property
    def epsilon(self) -> float:
        clock = None if self.explore_from is None else self.steps - self.explore_from
        return epsilon(self.cfg.learner, clock)

    # -- one step --------------------------------------------------------------------------
    def step(self) -> float | None:
        """One batched step of every env; returns the learner's loss (None before learning)."""
        td, b = self.td, self.cfg.env.n_envs
        obs = td["observation"]
        td["action"] = self.q.act(obs, self.u, self.epsilon, self.gen)
        nxt = self.env.step(td)["next"]
        # the env's own end of the sub-task (``terminated`` also holds the RM's uA)
        term, trunc = nxt["subtask_done"].reshape(b), nxt["truncated"].reshape(b)
        at_final = nxt["rm_state"] == self.trm.uA
        counter = nxt["rm_counterexample"].reshape(b)
        ended = term | trunc | counter
        relabel = self.tracker.with_done(
            nxt["cf_label"] if self.cfg.learner.teammate_coins else nxt["label"], term)
        batch = TensorDict({"observation": obs, "action": td["action"], "label": relabel,
                            "terminated": term, "done": ended,
                            "next": {"observation": nxt["observation"]}}, batch_size=[b])
        self.steps += b
        loss = self.q.observe(batch, self.steps)
        relearn = self._pending
        if ended.any():
            goal_l, counter_l = term.tolist(), counter.tolist()
            final_l = at_final.tolist()
            for env in ended.nonzero()[:, 0].tolist():
                trace = self.tracker.trace(env)
                if self.learn:
                    if goal_l[env]:
                        if self.examples.add_goal(trace):
                            relearn |= self._necessary_stale(trace)
                        relearn |= not final_l[env]
                    else:
                        self.examples.add_incomplete(trace)
                        relearn |= counter_l[env]
                self.stats.episodes += 1
                self.stats.goal_episodes += int(goal_l[env])
            nxt = self.env.reset(nxt.set("_reset", ended[:, None]))  # u0, empty traces
        self.td, self.u = nxt, self.tracker.rm_state
        if relearn and self.learn:
            self.relearn()
        return loss

    # -- relearning ------------------------------------------------------------------------
    def _necessary_stale(self, trace: tuple) -> bool:
        """With ``--necessary-events``: does the new goal trace ``trace`` shrink the set of
        events seen in every goal trace, or does the RM accept one of its derived incomplete
        traces (``deeprm.induction.necessary``)? Either way the RM must be relearnt."""
        if self._candidates is None:
            return False
        before = self._necessary
        seen = events(trace) & self._candidates
        self._necessary = seen if before is None else before & seen
        if self._necessary != before and before is not None:
            return True
        return any(self.rm.accepts(t) for t in derived_incomplete([trace], self._necessary))

    def relearn(self) -> bool:
        """LearnRM on all examples (plus, with ``--necessary-events``, the incomplete traces
        derived from the goal traces); on a change reset Q and recompute the RM states."""
        self._pending = False
        examples = self.examples
        if self._candidates is not None:
            examples = with_necessary_events(examples, self._candidates)
        t0 = time.perf_counter()
        budget = self.cfg.induction
        # an RM not proven minimal (anytime) is used, and the count whose proof ran out of
        # time is tried again here
        start = min(self.rm.n_states, self.unproven or self.rm.n_states)
        result = learn_rm(examples, propositions=self.props, start_states=start,
                          max_states=budget.max_rm_states, timeout=budget.induction_timeout)
        seconds = time.perf_counter() - t0
        faults.point("relearn")  # tests: killed between the inducer's answer and its use
        self.stats.inducer_calls += 1
        self.stats.inducer_seconds += seconds
        if result.rm is None:
            self.stats.inducer_failures += 1
            print(f"agent {self.index + 1}: {result.message}; keeping the current RM")
            return False
        self.unproven = result.unproven
        if not result.proven_minimal:
            print(f"agent {self.index + 1}: {result.message}; using it", file=sys.stderr)
        if result.rm == self.rm:
            return False
        self.set_rm(result.rm, seconds)
        return True

    def set_rm(self, rm: RewardMachine, seconds: float = 0.0) -> None:
        """Switch to ``rm``: reset (or warm-start) Q, recompute running envs' RM states."""
        old = self.rm
        if self.explore_from is None or self.cfg.learner.eps_restart:
            self.explore_from = self.steps  # Q starts afresh: so does exploration
        self.tracker.set_rm(rm)  # every running env's state, from its trace
        self.rm, self.trm = rm, self.tracker.tensor_rm
        survivors = None
        if self.cfg.learner.warm_start:
            survivors = {rm.index(s): old.index(s) for s in rm.states if s in old.states}
        self.q.reset(self.trm, survivors)
        self.stats.history.append(RMEvent(self.steps, rm, seconds, len(self.examples)))
        stale = self.tracker.rm_state == self.trm.uA  # accepted, the task not done
        if stale.any():
            for env in stale.nonzero()[:, 0].tolist():
                self.examples.add_incomplete(self.tracker.trace(env))
            self.td = self.env.reset(self.td.set("_reset", stale[:, None]))
            self._pending = True
        self.u = self.tracker.rm_state

    # -- checkpoints -----------------------------------------------------------------------
    def state_dict(self) -> dict:
        tracked = {k: v.clone() for k, v in self.tracker.state().items()}
        return {"q": self.q.state_dict(), "rm": self.rm, "trm_n": self.trm.n_states,
                "examples": self.examples, "stats": self.stats, "steps": self.steps,
                "td": self.td.clone(), "tracker": tracked,
                "env_rng": self.base.rng.get_state(), "gen": self.gen.get_state(),
                "pending": self._pending, "unproven": self.unproven,
                "explore_from": self.explore_from}

    def load_state_dict(self, state: dict) -> None:
        self.rm = state["rm"]
        self.tracker.set_rm(self.rm)
        self.tracker.load_state(state["tracker"])
        self.trm, self.u = self.tracker.tensor_rm, self.tracker.rm_state
        self.q.reset(self.trm)
        self.q.load_state_dict(state["q"])
        self.examples, self.stats, self.steps = state["examples"], state["stats"], state["steps"]
        self.td = state["td"]
        self.base.rng.set_state(state["env_rng"])
        self.gen.set_state(state["gen"])
        self._pending = state["pending"]
        self.unproven = state.get("unproven")
        self.explore_from = state["explore_from"]
        self._necessary = (necessary_events(self.examples.goal) & self._candidates
                           if self.examples.goal and self._candidates is not None else None)
