"""RM induction with clingo: traces, minimality, counterexamples, timeouts, noise, global."""

import json
import pickle
import tracemalloc
from dataclasses import replace

import pytest

from deeprm.envs.collect import collect_isolated
from deeprm.induction.__main__ import main as cli
from deeprm.induction.global_rm import learn_global
from deeprm.induction.inducer import Inducer, learn_rm
from deeprm.induction.synthetic import random_rm, rm_walk_traces
from deeprm.induction.traces import TraceError, TraceSet, as_trace, misfits, strip_empty
from deeprm.induction.tree import build_tree
from deeprm.rm import Edge, RewardMachine, equivalent, task_rms
from deeprm.tasks import local_propositions

TB_GLOBAL, TB_LOCAL = task_rms("three-buttons", 3)
RV_GLOBAL, RV_LOCAL = task_rms("rendezvous", 2)
A3_GOAL = [[], ["bg"], ["a3br"], ["a3lr"], ["a3br"], ["br"]]


def without_back_edge(rm):
    """The paper's learnt A2 RM: the true one without u3 -A2notR-> u2."""
    return replace(rm, edges=tuple(e for e in rm.edges if "a2lr" not in e.positives))


# -- traces -----------------------------------------------------------------------------
def test_add_goal_adds_every_strict_prefix():
    ts = TraceSet()
    assert ts.add_goal(A3_GOAL)
    assert len(ts.goal) == 1 and len(ts.incomplete) == 6  # the empty trace and 5 prefixes
    assert tuple(map(frozenset, A3_GOAL[:3])) in ts.incomplete
    assert not ts.add_goal(A3_GOAL) and not ts.add_incomplete(A3_GOAL[:2])  # de-duplicated


def test_a_long_goal_trace_keeps_its_prefixes_implicit(tmp_path):
    # every strict prefix of a goal trace is an incomplete example, but they are not stored
    # one tuple each: a goal trace of n labels took memory ~n**2 (30,000: MemoryError)
    n = 30_000
    labels = [["a"] if t % 2 else [] for t in range(n - 1)] + [["g"]]
    path = tmp_path / "long.jsonl"
    path.write_text(json.dumps({"outcome": "goal", "labels": labels}) + "\n"
                    + json.dumps({"outcome": "incomplete", "labels": labels[:7]}) + "\n"
                    + json.dumps({"outcome": "incomplete", "labels": [["g"], ["a"]]}) + "\n")
    tracemalloc.start()
    try:
        ts = TraceSet.load(path)
        assert len(ts) == 1 + n + 1 and len(ts.incomplete) == n + 1  # a prefix: nothing new
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 100 * 2**20, f"{peak / 2**20:.0f} MiB to load one goal trace"
    goal = as_trace(labels)
    assert ts.goal == {goal} and goal not in ts.incomplete
    assert goal[:12_345] in ts.incomplete and goal[:0] in ts.incomplete
    assert goal[:3] + (frozenset({"g"}),) not in ts.incomplete
    back = pickle.loads(pickle.dumps(ts))  # flat: no recursion per label
    assert back == ts and len(back) == len(ts)
    reach_g = RewardMachine(("a", "g"), ("u0", "uA"), "u0", "uA", (Edge("u0", "uA", "g"),))
    assert misfits(reach_g, ts) == ([], [as_trace([["g"], ["a"]])])
    reach_a = RewardMachine(("a", "g"), ("u0", "uA"), "u0", "uA", (Edge("u0", "uA", "a"),))
    assert misfits(reach_a, TraceSet(None, set(), {goal[:3], goal[:1]})) == ([], [goal[:3]])


def test_trace_sets_behave_as_sets_of_tuples():
    ts = TraceSet()
    ts.add_goal([["a"], ["b"], ["c"]])
    ts.add_incomplete([["b"]])
    ts.add_incomplete([["a"], ["c"]])
    a, b, c = (frozenset(x) for x in "abc")
    want = {(), (a,), (a, b), (b,), (a, c)}
    assert ts.incomplete == want and want == ts.incomplete and len(ts.incomplete) == 5
    assert set(ts.incomplete) == want and ts.goal | ts.incomplete == want | {(a, b, c)}
    assert not ts.goal & ts.incomplete and ts.incomplete - {(), (b,)} == {(a,), (a, b), (a, c)}
    assert [t for o, t in ts if o == "incomplete"] == [(), (a,), (b,), (a, b), (a, c)]
    copy = ts.copy()
    copy.incomplete.discard((a,))
    copy.incomplete.discard((a, b))
    assert (a,) in ts.incomplete and copy.incomplete == want - {(a,), (a, b)}
    assert copy.observed == ("a", "b", "c") and len(copy) == len(ts) - 2
    copy.add_goal([["a"], ["b"], ["d"]])  # its prefixes are incomplete again
    assert copy.incomplete == want | {(a, b)}
    assert TraceSet(None, {(a,)}, {(), (b,)}).incomplete == {(), (b,)}
    assert TraceSet.loads(ts.dumps()) == ts
    assert pickle.loads(pickle.dumps(copy)) == copy and list(copy) == list(copy.copy())


def test_jsonl_round_trip(tmp_path):
    ts = rm_walk_traces(TB_LOCAL[2], 50, seed=0)
    path = tmp_path / "t.jsonl"
    ts.save(path)
    first = json.loads(path.read_text().splitlines()[0])
    assert set(first) == {"outcome", "labels"} and first["outcome"] == "goal"
    back = TraceSet.load(path)
    assert back.goal == ts.goal and back.incomplete == ts.incomplete


@pytest.mark.parametrize("line, message", [
    ('{"outcome": "goal", "labels": [["bg"]', "t.jsonl:2: not valid JSON"),
    ('{"outcome": "win", "labels": []}', "t.jsonl:2: outcome must be 'goal' or 'incomplete'"),
    ('{"outcome": "goal", "labels": ["bg"]}', "t.jsonl:2: labels must be a list of lists"),
    ('{"outcome": "goal", "labels": [["bq"]]}', "t.jsonl:2: label 0 of the trace has unknown"),
])
def test_bad_trace_files(tmp_path, line, message):
    path = tmp_path / "t.jsonl"
    path.write_text('{"outcome": "incomplete", "labels": [[]]}\n' + line + "\n")
    with pytest.raises(TraceError, match=message.replace("(", r"\(").replace("[", r"\[")):
        TraceSet.load(path, propositions=["bg", "a3br", "a3lr", "br"])


BAD_TRACE_FILES = [  # (content, the TraceError's start after the file's name)
    (b'{"outcome": "goal", "labels": ' + b"[" * 100_000 + b"]" * 100_000 + b"}",
     ":2: not valid JSON: nested too deeply"),
    (b'{"outcome": "goal", "labels": [[]], "x": 1' + b"0" * 5000 + b"}",
     ":2: not valid JSON: Exceeds the limit"),
    (b'{"outcome": "goal", "labels": [["bg"], ["a3\xe9r"]]}', ":2: not UTF-8 text (byte 0xe9 at"),
    (b'{"outcome": "goal", "labels": [["bg"], ["a3 br"]]}',
     ":2: label 1 has an invalid proposition name 'a3 br'"),
    (b'{"outcome": "goal", "labels": [["9lives"]]}',
     ":2: label 0 has an invalid proposition name '9lives'"),
    (b'{"outcome": "goal", "labels": [["x\\u2028y"]]}',
     ":2: label 0 has an invalid proposition name 'x\\u2028y'"),
    (b'{"outcome": ' + b"[" * 50 + b"]" * 50 + b', "labels": []}',
     ":2: outcome must be 'goal' or 'incomplete', got [[[...]]]"),
]


@pytest.mark.parametrize("content, message", BAD_TRACE_FILES)
def test_bad_trace_files_are_one_trace_error_naming_file_and_line(tmp_path, content, message):
    path = tmp_path / "t.jsonl"
    path.write_bytes(b'{"outcome": "incomplete", "labels": [[]]}\n' + content + b"\n")
    with pytest.raises(TraceError) as err:
        TraceSet.load(path)
    assert str(err.value).startswith(f"{path}{message}"), str(err.value)[:300]
    assert len(str(err.value)) < 400
    assert cli([str(path)]) == 2  # python -m deeprm.induction: one error line, exit 2


@pytest.mark.parametrize("seconds", ["nan", "inf", "-inf"])
def test_cli_refuses_a_timeout_that_is_not_a_positive_number(tmp_path, capsys, seconds):
    path = tmp_path / "t.jsonl"
    path.write_text('{"outcome": "goal", "labels": [["a"]]}\n')
    with pytest.raises(SystemExit) as exit_:
        cli([str(path), f"--timeout={seconds}"])
    assert exit_.value.code == 2
    assert f"--timeout: must be a positive, finite number of seconds, got {seconds!r}" in \
        capsys.readouterr().err


def test_prefix_tree_strips_empty_labels_and_shares_prefixes():
    ts = TraceSet()
    ts.add_goal(A3_GOAL)
    ts.add_goal([["bg"], [], ["a3br"], ["br"]])
    tree = build_tree(ts)
    # stripped: bg a3br a3lr a3br br  and  bg a3br br  -> 6 nodes + the root share "bg a3br"
    assert tree.n_nodes == 7 and len(tree.accept) == 2
    assert all(label for label in tree.labels)


# -- learning ---------------------------------------------------------------------------
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_misfits_are_the_traces_accepts_gets_wrong(seed):
    """misfits (one delta_u per trace) agrees with rm.accepts trace by trace, on walks of
    one machine judged by another, with counterexamples whose prefixes are not examples."""
    truth, judge = random_rm(6, 6, seed), random_rm(6, 6, seed + 10)
    ts = rm_walk_traces(truth, 150, seed=seed)
    for t in list(ts.goal)[:10]:
        ts.add_incomplete(t + t)  # extends a goal trace; its longer prefixes are no examples
    want = ([t for t in ts.goal if not judge.accepts(t)],
            [t for t in ts.incomplete if judge.accepts(t)])
    got = misfits(judge, ts)
    assert got[0] and got[1]  # the judge gets some of each wrong
    assert [set(x) for x in got] == [set(x) for x in want]
    assert misfits(truth, rm_walk_traces(truth, 150, seed=seed)) == ([], [])


@pytest.mark.parametrize("truth", TB_LOCAL + RV_LOCAL, ids=["A1", "A2", "A3", "R1", "R2"])
def test_learns_the_papers_local_rms_when_traces_suffice(truth):
    ts = rm_walk_traces(truth, 400, seed=1)
    res = learn_rm(ts, propositions=truth.propositions, timeout=60)
    assert res.status == "ok"
    targets = [truth] + ([without_back_edge(truth)] if "a2lr" in truth.propositions else [])
    assert any(equivalent(res.rm, t, labels="events")[0] for t in targets), str(res.rm)
    assert misfits(res.rm, ts) == ([], [])


def test_minimality_one_state_fewer_is_unsatisfiable():
    ts = rm_walk_traces(TB_LOCAL[1], 300, seed=2)
    res = learn_rm(ts, timeout=60)
    n = res.rm.n_states
    fewer = learn_rm(ts, max_states=n - 1, timeout=60)
    assert fewer.status == "max_states" and fewer.rm is None
    assert [c.sat for c in fewer.calls] == [False] * (n - 2)


@pytest.mark.parametrize("agent", [0, 1, 2])
def test_env_traces_learnt_rm_agrees_with_the_papers_on_new_env_traces(three_buttons, agent):
    """From random exploration in the isolated env. The env gates events by its progress,
    so its traces pin the RM down only up to what the env can produce (the learnt RM may
    be smaller than the paper's); on fresh env traces both must classify alike."""
    train = collect_isolated(three_buttons, agent, 256, seed=0)
    res = learn_rm(train, propositions=local_propositions("three-buttons", 3, agent),
                   timeout=60)
    assert res.status == "ok" and train.goal
    test = collect_isolated(three_buttons, agent, 256, seed=1)
    truth = TB_LOCAL[agent]
    fresh = {strip_empty(t) for t in test.goal | test.incomplete}  # empty labels never move
    assert test.goal and len(fresh) >= 4
    for trace in fresh:
        assert res.rm.accepts(trace) == truth.accepts(trace)


def test_counterexample_changes_the_learnt_rm():
    inducer = Inducer(TB_LOCAL[2].propositions, timeout=60)
    ts = TraceSet()
    ts.add_goal(A3_GOAL)
    first = inducer.learn(ts).rm
    assert first.accepts([["br"]])  # nothing yet says br alone is not enough
    ts.add_incomplete([["br"]])
    second = inducer.learn(ts).rm
    assert not second.accepts([["br"]]) and second.accepts(A3_GOAL)
    assert not equivalent(first, second)[0]


def test_same_traces_same_rm():
    ts = rm_walk_traces(RV_LOCAL[0], 300, seed=3)
    assert learn_rm(ts).rm == learn_rm(ts).rm


def test_incremental_and_from_scratch_agree():
    ts = rm_walk_traces(TB_LOCAL[1], 300, seed=4)
    inc = Inducer(ts.observed)
    scratch = Inducer(ts.observed, incremental=False, subset=False)
    half = TraceSet()
    for i, (outcome, trace) in enumerate(ts):
        half.add(outcome, trace)
        if i % 100 == 99:
            a, b = inc.learn(half), scratch.learn(half)
            assert a.rm.n_states == b.rm.n_states
            assert all(a.rm.accepts(t) for t in half.goal)


def test_timeout_is_reported_not_a_wrong_rm():
    ts = rm_walk_traces(TB_GLOBAL, 1500, seed=5, length=(5, 60))
    res = learn_rm(ts, timeout=0.2)
    assert res.status == "timeout" and res.rm is None
    assert res.message.startswith("no RM found within")


def test_contradicting_examples_need_noise_mode():
    ts = TraceSet()
    ts.add_goal([["bg"], ["br"]])
    ts.add_incomplete([["bg"], [], ["br"]])  # the same trace once empty labels are stripped
    with pytest.raises(TraceError, match="contradicting examples"):
        learn_rm(ts)
    res = learn_rm(ts, noise=1)
    assert res.status == "ok" and res.violated == 1


def test_noise_mode_tolerates_flipped_labels():
    truth = TB_LOCAL[2]
    clean = rm_walk_traces(truth, 300, seed=6)
    noisy = TraceSet(clean.propositions, set(clean.goal), set(clean.incomplete))
    flipped = sorted((t for t in clean.incomplete if len(t) > 4), key=str)[:2]
    for t in flipped:  # two incomplete traces mislabelled as goal traces
        noisy.incomplete.discard(t)
        noisy.goal.add(t)
    tolerant = learn_rm(noisy, noise=2, timeout=60)
    assert tolerant.status == "ok" and 1 <= tolerant.violated <= 2
    assert equivalent(tolerant.rm, truth, labels="events")[0]
    assert misfits(tolerant.rm, noisy) == (sorted(flipped, key=len), [])
    try:  # without noise the flipped traces either contradict others or cost states
        strict = learn_rm(noisy, timeout=60)
        assert strict.rm is None or strict.rm.n_states > truth.n_states
    except TraceError as e:
        assert "contradicting examples" in str(e)


@pytest.mark.slow  # ~11 s: clingo minimises an 8-state RM's edges on multi-event labels
def test_global_rm_then_projection():
    team = rm_walk_traces(RV_GLOBAL, 1500, seed=7, length=(5, 50))
    local_props = [local_propositions("rendezvous", 2, i) for i in range(2)]
    global_rm, projected, res = learn_global(team, local_props, timeout=120)
    assert res.status == "ok" and global_rm.n_states == 8
    for rm, truth in zip(projected, RV_LOCAL, strict=True):
        assert equivalent(rm, truth, labels="events")[0]


# -- command line -----------------------------------------------------------------------
def test_cli(tmp_path, capsys):
    path = tmp_path / "a3.jsonl"
    rm_walk_traces(TB_LOCAL[2], 200, seed=8).save(path)
    assert cli([str(path), "--json"]) == 0
    out, err = capsys.readouterr()
    learnt = json.loads(out)
    assert learnt["initial"] == "u0" and learnt["final"] == "uA" and len(learnt["states"]) == 4
    assert "4 states: sat" in err and "3 states: unsat" in err
    assert cli([str(path), "--max-states", "3"]) == 1
    noisy = tmp_path / "noisy.jsonl"
    with open(noisy, "a") as f:  # one incomplete trace mislabelled as a goal trace
        f.write(path.read_text() + '{"outcome": "goal", "labels": [["a3br"], ["br"]]}\n')
    assert cli([str(noisy), "--noise", "1"]) == 0
    err = capsys.readouterr().err
    assert "1 example(s) given up" in err
    assert [x for x in err.splitlines() if "given up:" in x] == \
        ['  given up: goal [["a3br"], ["br"]]']
    bad = tmp_path / "bad.jsonl"
    bad.write_text("not json\n")
    assert cli([str(bad)]) == 2 and "bad.jsonl:1: not valid JSON" in capsys.readouterr().err


def test_hand_over_to_all_examples_keeps_the_rm_minimal_and_consistent():
    # slice_conflicts=1: every state count not settled without a conflict on the subset
    # is handed over to the solver on all examples, which must settle it
    ts = rm_walk_traces(TB_LOCAL[1], 300, seed=4)
    default, handed = learn_rm(ts), learn_rm(ts, slice_conflicts=1)
    assert handed.status == "ok"
    assert handed.rm.n_states == default.rm.n_states == TB_LOCAL[1].n_states
    assert [c.n_states for c in handed.calls] == [c.n_states for c in default.calls]
    assert misfits(handed.rm, ts) == ([], [])


@pytest.mark.slow  # a 10 s refutation that runs out of time, on purpose
def test_anytime_an_rm_not_proven_minimal_then_the_proof_is_tried_again():
    """rand-10-s1: refuting 9 states takes tens of seconds, more than the 10 s timeout,
    while CaDiCaL, started ahead on 10 states, has a model: LearnRM returns that RM (it
    fits every example), marked not proven minimal, and its next call starts at 9 again.
    Without ``anytime`` the same call has no RM. (A machine fast enough to refute 9
    states within 10 s learns the 10-state RM proven minimal: also checked.)"""
    from deeprm.induction.synthetic import random_rm, rm_walk_traces

    truth = random_rm(10, 9, seed=1)
    traces = rm_walk_traces(truth, 500, seed=1)
    inducer = Inducer(truth.propositions, timeout=10.0, max_states=12)
    res = inducer.learn(traces)
    assert res.status == "ok" and res.rm.n_states == 10 and misfits(res.rm, traces) == ([], [])
    if res.proven_minimal:  # 9 states refuted within the timeout
        assert res.unproven is None and [c.sat for c in res.calls][-2:] == [False, True]
        return
    assert res.unproven == 9 and [c.sat for c in res.calls][-2:] == [None, True]
    assert "not proven minimal (9 states ran out of time)" in res.message
    assert inducer.n_states == 9  # the next call tries to settle 9 states again
    again = inducer.learn(budget=1.0)
    assert again.calls[0].n_states == 9
    strict = Inducer(truth.propositions, timeout=10.0, max_states=12, anytime=False,
                     head_start=False)
    none = strict.learn(traces)
    assert none.status == "timeout" and none.rm is None and none.calls[-1].n_states == 9
