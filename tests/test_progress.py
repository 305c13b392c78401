"""LearnRM's progress while it runs: ``Inducer.learn(on_count=...)`` hears of each state
count as it is settled, ``Inducer.progress()`` says where a call is (for CaDiCaL on all
examples, its cubes refuted so far), and the CLI prints both on stderr as they come."""

from __future__ import annotations

import sys
import threading
import time

import deeprm.induction.__main__ as cli_module
import deeprm.induction.handover as handover_module
from deeprm.induction import sat
from deeprm.induction.inducer import Inducer
from deeprm.induction.result import CallStats, count_line, progress_line
from deeprm.induction.synthetic import random_rm, rm_walk_traces

TRUTH = random_rm(6, 7, seed=0)
TRACES = rm_walk_traces(TRUTH, 500, seed=0)  # needs all 6 states (README's rand-6-s0)


def stuck(report: dict):
    """A stand-in for a CaDiCaL subprocess: it reports ``report`` and then only sleeps."""
    script = f"import json, time; print(json.dumps({{'progress': {report!r}}}), flush=True); " \
             "time.sleep(60)"
    return lambda *args: sat.Pending({}, [sys.executable, "-c", script])


def sample(inducer: Inducer, run) -> tuple[object, list[dict]]:
    """``run()``'s result and ``inducer.progress()`` as a second thread saw it meanwhile."""
    seen, done = [], threading.Event()

    def watch() -> None:
        while not done.is_set():
            seen.append(inducer.progress())
            time.sleep(0.005)

    watcher = threading.Thread(target=watch)
    watcher.start()
    try:
        return run(), seen
    finally:
        done.set()
        watcher.join()


def test_each_count_is_heard_of_as_it_is_settled():
    inducer = Inducer(TRUTH.propositions)
    heard: list[tuple[CallStats, dict]] = []
    res = inducer.learn(TRACES, on_count=lambda c: heard.append((c, inducer.progress())))
    assert res.rm.n_states == TRUTH.n_states
    assert [c for c, _ in heard] == res.calls and len(res.calls) == TRUTH.n_states - 1
    # when a count is heard of, progress() still names it, with at least its seconds
    for c, p in heard:
        assert p["states"] == c.n_states and p["seconds"] >= c.seconds
    assert inducer.progress() == {}  # no call at work


def test_progress_names_the_count_and_cadicals_cubes(monkeypatch):
    # the count's CaDiCaL is past its rungs with 120 of 300 cubes refuted, the helper has
    # refuted 50 from the other end; neither gets further, so the count runs out of time
    monkeypatch.setattr(handover_module, "start",
                        stuck({"refuted_below": 120, "cubes": 300}))
    monkeypatch.setattr(handover_module, "sat_start", stuck({"refuted_from": 250}))
    monkeypatch.setattr(handover_module, "usable_cpus", lambda: 2)
    inducer = Inducer(TRUTH.propositions, slice_conflicts=1, head_start=False,
                      cube_helper=True, timeout=1.5)
    inducer.add(TRACES)
    res, seen = sample(inducer, inducer.learn)
    assert res.status == "timeout"
    last = res.calls[-1].n_states
    at_last = [p for p in seen if p.get("states") == last]
    assert {p["states"] for p in seen if p} <= {c.n_states for c in res.calls}
    assert [p["seconds"] for p in at_last] == sorted(p["seconds"] for p in at_last)
    full = [p for p in at_last if "refuted_from" in p]
    assert full and full[-1] == {"states": last, "seconds": full[-1]["seconds"],
                                 "cadical": True, "refuted_below": 120, "cubes": 300,
                                 "refuted_from": 250}
    assert progress_line(full[-1]).endswith(
        "(CaDiCaL on all examples: 120 of 300 cubes refuted, 50 more from the other end)")
    assert inducer.progress() == {}


def test_progress_lines():
    assert progress_line({}) == ""
    assert progress_line({"states": 9, "seconds": 41.6}) == "  9 states: working, 42 s so far"
    assert progress_line({"states": 9, "seconds": 3.2, "cadical": True}) == \
        "  9 states: working, 3 s so far (CaDiCaL on all examples)"
    assert progress_line({"states": 9, "seconds": 3.2, "cadical": True, "bound": 3}) == \
        "  9 states: working, 3 s so far (CaDiCaL on all examples, every state moving on " \
        "at most 3 events)"
    assert progress_line({"states": 11, "seconds": 75, "cadical": True,
                          "refuted_below": 2625, "cubes": 6141}) == \
        "  11 states: working, 75 s so far (CaDiCaL on all examples: 2,625 of 6,141 cubes " \
        "refuted)"
    helped = CallStats(11, False, 149.3, rounds=1, solver_nodes=0, tree_nodes=4119,
                       helped=True)
    assert count_line(CallStats(3, True, 0.01, rounds=2, solver_nodes=58, tree_nodes=4119)) \
        == "  3 states: sat        0.010 s  (2 rounds, 58/4119 tree nodes in the solver)"
    assert count_line(helped) == "  11 states: unsat    149.300 s  (1 round, 0/4119 tree " \
        "nodes in the solver; refuted where CaDiCaL's cubes met its helper's)"


def test_cadical_reports_its_rungs_then_its_cubes():
    truth = random_rm(8, 8, seed=1)  # its 6 states: no RM under any rung's bound
    inducer = Inducer(truth.propositions)
    inducer.add(rm_walk_traces(truth, 500, seed=1))
    reports: list[dict] = []
    answer = sat.decide(handover_module.question(inducer, 6), progress=reports.append)
    assert not answer["sat"]  # refuted: past every rung, then through every cube
    rungs = [bound for bound, _ in inducer.degree_rungs]
    assert reports[:len(rungs) + 1] == [{"bound": b} for b in rungs] + [{"bound": None}]
    assert reports[len(rungs) + 1]["refuted_below"] == 0 and "cubes" in reports[len(rungs) + 1]
    assert reports[-1]["refuted_below"] == reports[len(rungs) + 1]["cubes"]


def test_the_cli_prints_progress_while_a_count_is_at_work(monkeypatch, tmp_path, capsys):
    monkeypatch.setattr(cli_module, "HEARTBEAT", 0.1)
    monkeypatch.setattr(handover_module, "start", stuck({"refuted_below": 7, "cubes": 90}))
    monkeypatch.setattr(Inducer, "__init__", _with(Inducer.__init__, slice_conflicts=1,
                                                   head_start=False, cube_helper=False))
    path = tmp_path / "rand6.jsonl"
    TRACES.save(path)
    assert cli_module.main([str(path), "--timeout", "1"]) == 1
    err = capsys.readouterr().err.splitlines()
    beats = [line for line in err if "working" in line]
    assert beats and all("7 of 90 cubes refuted" in line for line in beats[-3:])
    counts = [line for line in err if line.startswith("  ") and "states:" in line
              and "working" not in line]
    assert counts[-1].split()[2] == "timeout"  # the count that ran out, after its beats
    assert err.index(counts[-1]) > err.index(beats[-1])


def _with(init, **fixed):
    def patched(self, *args, **kwargs):
        init(self, *args, **{**kwargs, **fixed})
    return patched
