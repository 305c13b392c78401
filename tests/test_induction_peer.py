"""benchmarks/induction_peer.py: the examples the peer dfa-identify gets, and the
speed-up column of the induction benchmark."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

import induction_peer  # noqa: E402  (benchmarks/induction_peer.py)

from deeprm.induction.traces import TraceSet  # noqa: E402


def labels(*props: str) -> list[frozenset[str]]:
    """A trace, one label per argument: propositions joined by '+', '' the empty label."""
    return [frozenset(p.split("+")) if p else frozenset() for p in props]


def test_peer_examples_strip_empty_labels_and_merge_duplicates() -> None:
    traces = TraceSet(("a", "b", "c"))
    traces.add_goal(labels("a", "", "b+c"))
    traces.add_goal(labels("", "a", "b+c"))  # the same word once empty labels are stripped
    traces.add_incomplete(labels("c", "", ""))
    ex = induction_peer.peer_examples(traces)
    assert ex["accepting"] == [["a", "b+c"]]
    # a goal trace's strict prefixes are incomplete (stripped and merged), as is ["c"]
    assert ex["rejecting"] == [[], ["a"], ["c"]]


def test_speed_up_is_the_peer_over_ours() -> None:
    assert induction_peer.speed_up(0.5, 26.0, None) == "52x"
    assert induction_peer.speed_up(2.0, 5.0, None) == "2.5x"
    # below a microsecond ours counts as one, so a near-zero time gives no huge ratio
    assert induction_peer.speed_up(0.0, 1.0, None) == "1000000x"


def test_speed_up_after_a_peer_timeout_is_a_lower_bound_or_none() -> None:
    assert induction_peer.speed_up(0.04, None, 120.0) == ">3000x"
    assert induction_peer.speed_up(40.0, None, 120.0) == ">3x"
    assert induction_peer.speed_up(150.0, None, 120.0) == "-"  # stopped before ours ended
    assert induction_peer.speed_up(None, 3.0, None) == "-"  # ours ran out


def test_secs_keeps_small_times_readable() -> None:
    assert induction_peer.secs(12.345) == "12.35"
    assert induction_peer.secs(0.0089) == "0.0089"
    assert induction_peer.secs(1.5e-5) == "1.5e-05"
