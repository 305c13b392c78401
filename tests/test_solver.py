"""clingo on rm.lp (deeprm.induction.solver): the prover never changes what LearnRM returns, and
both symmetry breakings prove the same minimal state count."""

from __future__ import annotations

import pytest

from deeprm.induction.inducer import Inducer, learn_rm
from deeprm.induction.solver import Prover
from deeprm.induction.synthetic import random_rm, rm_walk_traces
from deeprm.induction.traces import TraceSet
from deeprm.induction.tree import build_tree
from deeprm.rm import equivalent

# -- prover
TRUTH = random_rm(6, 7, seed=0)
TRACES = rm_walk_traces(TRUTH, 500, seed=0)  # needs all 6 states (README's rand-6-s0)


def test_prover_refutes_too_few_states_and_not_enough():
    inducer = Inducer(TRUTH.propositions)
    inducer.add(TRACES)
    too_few = Prover(inducer, 5, 1, "trendy")
    enough = Prover(inducer, 6, 1, "trendy")
    try:
        assert too_few.wait(60) and enough.wait(60)
        assert too_few.unsat
        assert not enough.unsat  # a model exists: the prover has nothing to refute
    finally:
        too_few.close()
        enough.close()


def test_same_rm_with_and_without_the_prover():
    # tiny slices: the prover starts at the first state count that is not solved at once
    kw = dict(propositions=TRUTH.propositions, slice_conflicts=1)
    with_prover = learn_rm(TRACES, prover="trendy", **kw)
    alone = learn_rm(TRACES, prover=None, **kw)
    assert with_prover.status == alone.status == "ok"
    assert with_prover.rm == alone.rm
    assert [c.n_states for c in with_prover.calls] == [c.n_states for c in alone.calls]
    assert [c.sat for c in with_prover.calls] == [c.sat for c in alone.calls]
    assert with_prover.rm.n_states == 6
    assert equivalent(with_prover.rm, TRUTH, labels="events")[0]


def test_an_unknown_configuration_is_one_clear_error():
    with pytest.raises(ValueError, match="prover must be one of clasp's configurations"):
        Inducer(TRUTH.propositions, prover="trndy")


# -- symmetry
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_same_minimal_size_under_both_symmetry_breakings(seed):
    truth = random_rm(6, 7, seed)
    traces = rm_walk_traces(truth, 300, seed=seed)
    tree = build_tree(traces)
    sizes = {}
    for symmetry in ("bfs", "first-use"):
        res = learn_rm(traces, propositions=truth.propositions, symmetry=symmetry)
        assert res.status == "ok"
        assert not tree.misclassified(res.rm)  # goal traces accepted, incomplete rejected
        sizes[symmetry] = res.rm.n_states
        fewer = learn_rm(traces, propositions=truth.propositions, symmetry=symmetry,
                         start_states=res.rm.n_states - 1, max_states=res.rm.n_states - 1)
        assert fewer.status == "max_states"  # minimal under this numbering too
    assert sizes["bfs"] == sizes["first-use"] == truth.n_states  # these walks force 6


def test_first_use_survives_traces_added_in_batches():
    """The grounding order only grows at its end, so constraints grounded for earlier
    batches stay valid: batch by batch, the incremental solver ends at the one-shot size."""
    truth = random_rm(6, 7, 3)
    traces = rm_walk_traces(truth, 300, seed=3)
    one_shot = learn_rm(traces, propositions=truth.propositions, symmetry="first-use")
    inducer = Inducer(truth.propositions, symmetry="first-use")
    goal, incomplete = sorted(traces.goal), sorted(traces.incomplete)
    for k in range(4):
        batch = TraceSet(truth.propositions)
        for t in goal[k::4]:
            batch.add_goal(list(t))
        for t in incomplete[k::4]:
            batch.add_incomplete(list(t))
        res = inducer.learn(batch)
        assert res.status == "ok" and not inducer.tree.misclassified(res.rm)
    assert res.rm.n_states == one_shot.rm.n_states


def test_an_unknown_symmetry_breaking_is_one_clear_error():
    with pytest.raises(ValueError, match="symmetry must be one of bfs, first-use, got 'dfs'"):
        Inducer(("a",), symmetry="dfs")
