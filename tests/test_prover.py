"""The prover (deeprm.induction.solver.Prover): a second solver thread that may refute a
state count early. It must never change what LearnRM returns."""

from __future__ import annotations

import pytest

from deeprm.induction.collect import random_rm, rm_walk_traces
from deeprm.induction.inducer import Inducer, learn_rm
from deeprm.induction.solver import Prover
from deeprm.rm import equivalent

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
