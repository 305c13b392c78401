"""The global baseline (paper Sec. 3.1): learn one RM from team traces, then project it.

Team traces label each step with the union of the agents' labels. One RM is learnt over the
team propositions with the same inducer, then projected onto each agent's local proposition
set (Neary et al. 2021, :func:`deeprm.rm.project`). The paper's ILASP learner timed out
after 1 h on ThreeButtons' 8-state global RM.
"""

from __future__ import annotations

from collections.abc import Sequence

from deeprm.induction.inducer import Inducer, InductionResult
from deeprm.induction.traces import TraceSet
from deeprm.rm import RewardMachine, project


def learn_global(
    team_traces: TraceSet,
    local_props: Sequence[Sequence[str]],
    *,
    propositions: Sequence[str] | None = None,
    **kwargs,
) -> tuple[RewardMachine | None, list[RewardMachine], InductionResult]:
    """``(global RM, its projection onto each agent, the inducer's result)``; the RMs are
    None / empty when the inducer found none (see ``result.message``)."""
    props = tuple(propositions) if propositions is not None else tuple(
        dict.fromkeys(p for ps in local_props for p in ps))
    result = Inducer(props, **kwargs).learn(team_traces)
    if result.rm is None:
        return None, [], result
    return result.rm, [project(result.rm, tuple(ps)) for ps in local_props], result
