"""Inducer's options are checked up front (``deeprm.induction.options``): a value of the
wrong kind or out of range gets one error that names it, every such value at once."""

from __future__ import annotations

import pytest

from deeprm.induction.inducer import Inducer, learn_rm
from deeprm.induction.options import InducerOptions
from deeprm.induction.traces import TraceSet

PROPS = ("a", "b")


@pytest.mark.parametrize("kwargs, says", [
    ({"head_start": "no"}, "head_start must be True or False or None, got 'no'"),
    ({"suffix_pairs": 1}, "suffix_pairs must be True or False, got 1"),
    ({"hand_over_at_once": None}, "hand_over_at_once must be True or False, got None"),
    ({"optimise": "yes"}, "optimise must be True or False, got 'yes'"),
    ({"batch": 0}, "batch must be an integer >= 1, got 0"),
    ({"slice_conflicts": 2.5}, "slice_conflicts must be an integer >= 1, got 2.5"),
    ({"opt_conflicts": True}, "opt_conflicts must be an integer >= 1, got True"),
    ({"max_states": 1}, "max_states must be an integer >= 2, got 1"),
    ({"noise": -1}, "noise must be an integer >= 0, got -1"),
    ({"cube_events": -3}, "cube_events must be an integer >= 0, got -3"),
    ({"timeout": 0}, "timeout must be a positive number of seconds, got 0"),
    ({"timeout": "5"}, "timeout must be a positive number of seconds, got '5'"),
    ({"symmetry": "dfs"}, "symmetry must be one of bfs, first-use, got 'dfs'"),
    ({"degree_rungs": ((2,),)}, "degree_rungs must be (K, conflicts) pairs"),
    ({"full_solver": "z3"}, "full_solver must be one of cadical, clingo, got 'z3'"),
    ({"configuration": "fast"}, "configuration must be one of clasp's configurations"),
])
def test_a_bad_option_is_named(kwargs, says):
    with pytest.raises(ValueError) as exc:
        Inducer(PROPS, **kwargs)
    assert says in str(exc.value)


def test_every_bad_option_is_named_at_once():
    with pytest.raises(ValueError) as exc:
        learn_rm(TraceSet(PROPS), propositions=PROPS, head_start="no", batch=0,
                 symmetry="dfs")
    text = str(exc.value)
    assert "head_start" in text and "batch" in text and "symmetry" in text
    assert text.count(";") == 2


def test_the_defaults_and_the_cpu_choices_pass():
    assert Inducer(PROPS).options == InducerOptions()  # frozen, checked on construction
    with pytest.raises(ValueError, match="batch must be an integer >= 1, got 0"):
        InducerOptions(batch=0)
    with pytest.raises(ValueError, match="timeout must be a positive number"):
        InducerOptions(timeout=float("nan"))
    with pytest.raises(ValueError, match="either options= or keyword settings"):
        Inducer(PROPS, InducerOptions(), batch=2)
    inducer = Inducer(PROPS, head_start=None, cube_helper=None, timeout=1.5)
    assert isinstance(inducer.head_start, bool) and isinstance(inducer.cube_helper, bool)
    assert Inducer(PROPS, head_start=False, cube_helper=True, timeout=2).timeout == 2


@pytest.mark.parametrize("props", [(), ("a", "a")])
def test_propositions_must_be_distinct_and_non_empty(props):
    with pytest.raises(ValueError, match="propositions must be distinct and non-empty"):
        Inducer(props)
