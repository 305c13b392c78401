"""One agent's part of Algorithm 1 (paper, Sec. 3.2): its examples, its RM and LearnRM.

The team's envs, RM tracking and Q-learning are stepped for all agents at once
(:class:`~deeprm.training.team.Team`); what stays per agent is what is decided per
episode. When one of agent i's isolated episodes ends, with RM learning on (``learn``):

* goal trace (the env says the sub-task is done): add it and its strict prefixes;
* counterexample (u_{t+1} = uA but the sub-task is not done): add it as incomplete;
* timeout (T steps): add it as incomplete.

If the current RM misclassifies a new example (a goal trace it does not accept, any
counterexample), the RM is relearnt, once per step for all of the step's new examples
(``LearnRM`` grows the state count from the current one until an RM fits). On a change the
team resets agent i's Q-function (``InitializeQ``) and recomputes its running envs' RM
states from their traces.

Traces are kept without their empty labels: every RM edge needs a positive literal, so empty
labels never move an RM (:func:`deeprm.induction.traces.strip_empty`).
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field

from deeprm.config import Config
from deeprm.envs.layout import GridMap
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
from deeprm.training.qlearners import epsilon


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
    """Agent ``index`` (0-indexed): its examples, RM, statistics and exploration clock."""

    def __init__(self, cfg: Config, gridmap: GridMap, index: int, rm: RewardMachine, *,
                 learn: bool, propositions: tuple[str, ...]) -> None:
        self.cfg, self.index, self.learn = cfg, index, learn
        self.props = propositions
        self.examples = TraceSet(self.props)
        self.rm = rm
        self.stats = AgentStats(history=[RMEvent(0, rm)])
        # exploration clock: a learning agent explores fully until its first RM change
        # (its first goal trace: before it, no reward exists to exploit)
        self.explore_from: int | None = None if learn else 0
        self.pending = False  # a running trace became a counterexample after a relearn
        self.unproven: int | None = None  # a state count LearnRM could not yet refute
        self._necessary: frozenset[str] | None = None  # events in every goal trace so far
        self._candidates = necessary_candidates(cfg.induction.necessary_events, gridmap, index)

    def epsilon(self, steps: int) -> float:
        """Exploration after ``steps`` transitions."""
        clock = None if self.explore_from is None else steps - self.explore_from
        return epsilon(self.cfg.learner, clock)

    def end_episode(self, trace: tuple, goal: bool, final: bool, counter: bool) -> bool:
        """Record an ended episode's ``trace`` (``goal``: the sub-task done; ``final``: the
        RM is in uA; ``counter``: uA without the sub-task); whether LearnRM must run."""
        self.stats.episodes += 1
        self.stats.goal_episodes += int(goal)
        if not self.learn:
            return False
        if not goal:
            self.examples.add_incomplete(trace)
            return counter
        relearn = not final
        if self.examples.add_goal(trace):
            relearn |= self._necessary_stale(trace)
        return relearn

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

    def relearn(self) -> tuple[RewardMachine, float] | None:
        """LearnRM on all examples (plus, with ``--necessary-events``, the incomplete traces
        derived from the goal traces): the new RM and the seconds it took, or None when
        the RM stays (the same RM, or the inducer failed)."""
        self.pending = False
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
            return None
        self.unproven = result.unproven
        if not result.proven_minimal:
            print(f"agent {self.index + 1}: {result.message}; using it", file=sys.stderr)
        if result.rm == self.rm:
            return None
        return result.rm, seconds

    def switch(self, rm: RewardMachine, steps: int, seconds: float = 0.0
               ) -> dict[int, int] | None:
        """Adopt ``rm`` after ``steps`` transitions; the states that survive from the old
        RM, ``{new index: old index}`` (for ``--warm-start``)."""
        old = self.rm
        if self.explore_from is None or self.cfg.learner.eps_restart:
            self.explore_from = steps  # Q starts afresh: so does exploration
        self.rm = rm
        self.stats.history.append(RMEvent(steps, rm, seconds, len(self.examples)))
        if not self.cfg.learner.warm_start:
            return None
        return {rm.index(s): old.index(s) for s in rm.states if s in old.states}

    # -- checkpoints -----------------------------------------------------------------------
    def state_dict(self) -> dict:
        return {"rm": self.rm, "examples": self.examples, "stats": self.stats,
                "pending": self.pending, "unproven": self.unproven,
                "explore_from": self.explore_from}

    def load_state_dict(self, state: dict) -> None:
        self.rm, self.examples, self.stats = state["rm"], state["examples"], state["stats"]
        self.pending = state["pending"]
        self.unproven = state.get("unproven")
        self.explore_from = state["explore_from"]
        self._necessary = (necessary_events(self.examples.goal) & self._candidates
                           if self.examples.goal and self._candidates is not None else None)
