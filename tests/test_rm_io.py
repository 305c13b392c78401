"""RM files: JSON, text, original format, DOT; round trips, dispatch, atomic writes, errors."""

from __future__ import annotations

import json
import subprocess
import sys
import warnings
from pathlib import Path

import pytest

from deeprm.rm import (
    Edge,
    RewardMachine,
    RMError,
    RMWarning,
    detect_format,
    from_json,
    from_original,
    from_text,
    load,
    loads,
    save,
    to_dot,
    to_json,
    to_original,
    to_text,
)
from deeprm.rm.library import rendezvous_global, task_rms, three_buttons_local

ROOT = Path(__file__).resolve().parents[1]
A2 = three_buttons_local(1)
ROUND_TRIP = [*task_rms("three-buttons", 3)[1], task_rms("three-buttons", 3)[0]] + [
    rendezvous_global(n) for n in (2, 3)
]

A2_TEXT = """\
# ThreeButtons, agent A2
propositions: by bg a2br a2lr br
states: u0 u1 u2 u3 uA
initial: u0
final: uA
u0 -> u1 : by
u1 -> u2 : bg   # green button
u2 -> u3 : a2br
u3 -> u2 : !br & a2lr
u3 -> uA : br & !a2lr
"""


@pytest.mark.parametrize("rm", ROUND_TRIP, ids=lambda rm: repr(rm)[:40])
def test_round_trips(rm: RewardMachine) -> None:
    assert from_json(to_json(rm)) == rm
    assert from_text(to_text(rm)) == rm
    assert from_text(str(rm)) == rm
    assert from_original(to_original(rm), propositions=rm.propositions) == rm
    for text in (to_json(rm), to_text(rm), to_original(rm)):
        assert loads(text, propositions=rm.propositions) == rm


def test_json_schema() -> None:
    rm = RewardMachine(
        ("a2br", "br"), ("u0", "u1", "uA"), "u0", "uA",
        (Edge("u0", "u1", "a2br"), Edge("u1", "uA", "br & !a2br")),
    )  # fmt: skip
    assert json.loads(to_json(rm)) == {
        "propositions": ["a2br", "br"],
        "states": ["u0", "u1", "uA"],
        "initial": "u0",
        "final": "uA",
        "edges": [
            {"src": "u0", "dst": "u1", "formula": ["a2br"]},
            {"src": "u1", "dst": "uA", "formula": ["br", "!a2br"]},
        ],
    }
    assert to_json(rm).count("\n") == 10  # one edge a line


def test_text_format() -> None:
    assert from_text(A2_TEXT) == A2
    assert to_text(A2).splitlines()[:4] == [
        "propositions: by bg a2br a2lr br",
        "states: u0 u1 u2 u3 uA",
        "initial: u0",
        "final: uA",
    ]
    assert "u3 -> u2 : a2lr & !br" in to_text(A2).splitlines()


def test_original_import_applies_the_negations_rule() -> None:
    text = "0 # initial state\n(0,1,'by',0)\n(1,2,'bg',0)\n(2,3,'a2br',0)\n(3,2,'a2lr',0)\n"
    text += "(3, 4, 'br', 1) # red\n(4, 4, 'True', 0)\n"
    rm = from_original(text)
    assert rm == A2
    assert [str(e) for e in rm.outgoing("u3")] == ["u3 -> u2 : a2lr & !br", "u3 -> uA : br & !a2lr"]
    # propositions default to the order of first appearance
    assert from_original(
        text.replace("(0,1,'by',0)\n(1,2,'bg',0)", "(1,2,'bg',0)\n(0,1,'by',0)")
    ).propositions == ("bg", "by", "a2br", "a2lr", "br")


def test_original_state_naming() -> None:
    rm = from_original("3\n(3, 0, 'a', 0)\n(0, 5, 'b', 0)\n(5, 7, 'c', 1)\n(0, 0, 'd', 0)\n")
    assert rm.states == ("u0", "u3", "u5", "uA")  # initial 3 is u0; state 0 takes the name u3
    assert rm.traverse([{"a"}, {"d"}, {"b"}, {"c"}]) == ["u0", "u3", "u3", "u5", "uA"]
    assert rm.propositions == ("a", "b", "c")  # the self-loop on 'd' is dropped
    assert to_original(rm).splitlines()[0] == "0 # initial state u0"


def test_to_original_needs_an_event_rm() -> None:
    rm = RewardMachine(("a", "b"), ("u0", "uA"), "u0", "uA", (Edge("u0", "uA", "a & b"),))
    with pytest.raises(RMError, match="needs an event RM"):
        to_original(rm)


def test_dot() -> None:
    dot = to_dot(A2, name="A2")
    assert dot.startswith('digraph "A2" {')
    assert '"uA" [shape=doublecircle];' in dot
    assert '__start -> "u0";' in dot and "__start [shape=none" in dot
    assert '"u3" -> "u2" [label="a2lr ∧ ¬br"];' in dot
    assert '"u3" -> "u2" [label="a2lr & !br"];' in to_dot(A2, ascii_only=True)
    rm = RewardMachine(("a", "b"), ("u0", "uA"), "u0", "uA",
                       (Edge("u0", "uA", "a & !b"), Edge("u0", "uA", "b & !a")))  # fmt: skip
    assert '"u0" -> "uA" [label="a ∧ ¬b\\nb ∧ ¬a"];' in to_dot(rm)  # parallel edges: one arrow


def test_format_detection() -> None:
    assert detect_format(to_json(A2)) == "json"
    assert detect_format(to_text(A2)) == "text"
    assert detect_format("# comment\n\n  0 # initial\n(0, 1, 'a', 1)\n") == "original"
    assert detect_format(to_original(A2)) == "original"


@pytest.mark.parametrize(
    ("name", "check"),
    [("a.json", "{"), ("a.rm", "propositions:"), ("a.txt", "propositions:"), ("a.orig", "0 #"),
     ("a.dot", "digraph")],
)  # fmt: skip
def test_save_picks_format_by_extension(tmp_path: Path, name: str, check: str) -> None:
    path = tmp_path / "sub" / name
    save(A2, path)
    assert path.read_text(encoding="utf-8").startswith(check)
    if name != "a.dot":
        assert load(path) == A2
    assert [p.name for p in path.parent.iterdir()] == [name]  # no temporary file left


def test_failed_save_leaves_nothing_behind(tmp_path: Path) -> None:
    path = tmp_path / "rm.orig"
    path.write_text("old", encoding="utf-8")
    not_event = RewardMachine(("a", "b"), ("u0", "uA"), "u0", "uA", (Edge("u0", "uA", "a & b"),))
    with pytest.raises(RMError):
        save(not_event, path)
    assert path.read_text(encoding="utf-8") == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["rm.orig"]


def test_load_reports_unreadable_files(tmp_path: Path) -> None:
    with pytest.raises(RMError, match=r"missing\.rm: cannot read: No such file"):
        load(tmp_path / "missing.rm")


def _lines(*edges: str, header: str = "") -> str:
    base = "propositions: by bg a2br a2lr br\nstates: u0 u1 u2 u3 uA\ninitial: u0\nfinal: uA\n"
    return header + base + "".join(e + "\n" for e in edges)


BAD_TEXT = [
    (_lines("u0 -> u1 : by", "u1 -> u9 : bg"),
     "a2.rm:6: unknown state 'u9' (states: u0 u1 u2 u3 uA)"),
    (_lines("u0 -> u1 : a2bt"),
     "a2.rm:5: edge 'u0 -> u1 : a2bt': unknown proposition 'a2bt' (did you mean 'a2br'?)"),
    (_lines("u0 -> u1 : by", "u0 -> u2 : bg"), "a2.rm:6: non-deterministic: edges"),
    (_lines("u0 -> u1 : by & !by"), "a2.rm:5: contradictory formula (by and !by)"),
    (_lines("u0 -> u1 : !by"), "a2.rm:5: formula '!by' has no positive literal"),
    (_lines("u0 -> u1 :"), "a2.rm:5: empty formula"),
    (_lines("uA -> u1 : by"), "a2.rm:5: edge 'uA -> u1 : by' leaves the final state uA"),
    (_lines("u1 -> u1 : by"), "a2.rm:5: self-loop edge"),
    (_lines("u0 => u1 : by"), "a2.rm:5: expected 'key: values' or 'src -> dst : formula'"),
    (_lines("u0 -> u1 by"), "a2.rm:5: expected 'src -> dst : formula', got 'u0 -> u1 by'"),
    (_lines(header="start: u0\n"), "a2.rm:1: unknown header 'start'"),
    (_lines(header="final: u3\n"), "a2.rm:5: second 'final:' line (the first is line 1)"),
    ("propositions: a\nstates: u0 uA\ninitial: u0\n", "a2.rm: missing 'final:' line"),
    ("propositions: a\nstates: u0 uA\ninitial: u0 uA\nfinal: uA\n",
     "a2.rm:3: 'initial:' needs exactly one state"),
    ("propositions: a\nstates: u0 uA\ninitial: u1\nfinal: uA\n",
     "a2.rm:3: initial state: unknown state 'u1'"),
    ("propositions: a a\nstates: u0 uA\ninitial: u0\nfinal: uA\n",
     "a2.rm:1: duplicate proposition 'a'"),
]  # fmt: skip


@pytest.mark.parametrize(("text", "message"), BAD_TEXT)
def test_bad_text_files(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "a2.rm"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(RMError) as err:
        load(path)
    assert str(err.value).startswith(str(tmp_path / message))
    assert "\n" not in str(err.value)


GOOD = json.loads(to_json(A2))


def _json(**changes: object) -> str:
    data = {**GOOD, **changes}
    return json.dumps({k: v for k, v in data.items() if v is not None})


EDGES = GOOD["edges"]
BAD_JSON = [
    ('{"propositions": [\n "a",\n}', "a.json:3: invalid JSON: Expecting value"),
    ("{}", "a.json: missing key 'propositions'"),
    ("[1]", "a.json: JSON of the wrong shape: expected an object with keys"),
    (_json(final=None), "a.json: missing key 'final'"),
    (_json(comment="x"), "a.json: comment: unknown key 'comment'"),
    (_json(states="u0 uA"), "a.json: states: expected a list of strings"),
    (_json(initial=0), "a.json: initial: expected a state name, got 0"),
    (_json(edges=[*EDGES[:2], {"src": "u2", "dst": "u3", "formula": []}]),
     "a.json: edges[2].formula: empty formula"),
    (_json(edges=[*EDGES[:1], {"src": "u1", "dst": "u2"}]),
     "a.json: edges[1]: missing key 'formula'"),
    (_json(edges=[*EDGES[:1], {"src": "u1", "dst": "u9", "formula": ["bg"]}]),
     "a.json: edges[1]: unknown state 'u9' (states: u0 u1 u2 u3 uA)"),
    (_json(edges=[*EDGES, {"src": "u3", "dst": "u1", "formula": ["br"]}]),
     f"a.json: edges[{len(EDGES)}]: non-deterministic"),
    (_json(edges=[{"src": "u0", "dst": "u1", "formula": ["yb"]}]),
     "a.json: edges[0]: edge 'u0 -> u1 : yb': unknown proposition 'yb'"),
    (_json(initial="uA"), "a.json: final: the initial and final states must differ"),
]  # fmt: skip


@pytest.mark.parametrize(("text", "message"), BAD_JSON)
def test_bad_json_files(text: str, message: str) -> None:
    with pytest.raises(RMError) as err:
        from_json(text, source="a.json")
    assert str(err.value).startswith(message)


BAD_ORIGINAL = [
    ("(0, 1, 'a', 1)\n", "x.orig:1: expected the initial state (an integer) first"),
    ("0\n(0, 1, a, 1)\n", "x.orig:2: expected (u_from, u_to, 'event', reward), got '(0, 1, a, 1)'"),
    ("0\n(0, 1, 'a', 2)\n", "x.orig:2: reward must be 0 or 1, got 2"),
    ("0\n(0, 1, 'True', 0)\n", "x.orig:2: 'True' may only mark an absorbing state"),
    ("0\n(0, 1, 'a', 1)\n(0, 2, 'b', 1)\n",
     "x.orig:3: reward 1 into state 2, but state 1 is already the terminal state (line 2)"),
    ("0\n(0, 1, 'a', 0)\n", "x.orig: no transition has reward 1"),
    ("0\n(0, 1, 'a', 0)\n(0, 1, 'b', 1)\n",
     "x.orig:2: transition into the terminal state 1 must have reward 1"),
    ("0\n(0, 1, 'a', 1)\n(1, 0, 'b', 0)\n", "x.orig:3: transition out of the terminal state 1"),
    ("0\n(0, 1, 'a', 0)\n(0, 2, 'a', 0)\n(1, 2, 'b', 1)\n",
     "x.orig:3: state 0 already goes to 1 on 'a' (line 2)"),
    ("# only a comment\n", "x.orig: empty file"),
]  # fmt: skip


@pytest.mark.parametrize(("text", "message"), BAD_ORIGINAL)
def test_bad_original_files(text: str, message: str) -> None:
    with pytest.raises(RMError) as err:
        from_original(text, source="x.orig")
    assert str(err.value).startswith(message)


def test_original_with_fixed_propositions() -> None:
    text = "0\n(0, 1, 'by', 0)\n(1, 2, 'bgg', 1)\n"
    with pytest.raises(RMError) as err:
        from_original(text, propositions=A2.propositions, source="x.orig")
    assert str(err.value) == (
        "x.orig:3: unknown proposition 'bgg' (did you mean 'bg'?) "
        "(propositions: by bg a2br a2lr br)"
    )
    rm = from_original(text.replace("bgg", "bg"), propositions=A2.propositions)
    assert rm.propositions == A2.propositions and rm.accepts([{"by"}, {"bg"}])


HEAD_JSON = '{"propositions": ["a"], "states": ["u0", "uA"], "final": "uA", "edges": [], '
BAD_FILES = [  # (file name, content, the error's start): each the loader's own RMError
    ("deep.json", HEAD_JSON + '"initial": ' + "[" * 100_000 + "]" * 100_000 + "}",
     "deep.json: invalid JSON: nested too deeply"),
    ("huge.json", HEAD_JSON + '"initial": 1' + "0" * 5000 + "}",
     "huge.json: invalid JSON: a number too large"),
    ("list.json", '[{"propositions": ["a"]}]\n',
     "list.json: JSON of the wrong shape: expected an object with keys propositions, states, "
     "initial, final, edges, got a list"),
    ("null.json", "null\n", "null.json: JSON of the wrong shape: expected an object"),
    ("deep-edge.json", _json(edges=[{"src": [[[[["u0"]]]]], "dst": "uA", "formula": ["by"]}]),
     "deep-edge.json: edges[0].src: expected a state name, got [[[[...]]]]"),
    ("huge.orig", "0\n(0, 1" + "0" * 5000 + ", 'a', 1)\n",
     "huge.orig:2: state number 10000"),
    ("huge-initial.orig", "1" * 5000 + "\n(0, 1, 'a', 1)\n",
     "huge-initial.orig:1: state number 1111"),
    ("superscript.rm", "\u00b2\n", "superscript.rm:1: expected 'key: values'"),
    ("latin1.rm", _lines("u0 -> u1 : by").replace("u0 -> u1", "u0 -> u\xe9"),
     "latin1.rm:5: not UTF-8 text (byte 0xe9 at column 8)"),
]  # fmt: skip


@pytest.mark.parametrize(("name", "text", "message"), BAD_FILES)
def test_bad_files_are_one_rm_error_naming_file_and_place(tmp_path: Path, name: str, text: str,
                                                         message: str) -> None:
    path = tmp_path / name
    path.write_bytes(text.encode("latin-1" if "latin1" in name else "utf-8"))
    with pytest.raises(RMError) as err:
        load(path)
    assert str(err.value).startswith(str(tmp_path / message)), str(err.value)[:300]
    assert "\n" not in str(err.value) and len(str(err.value)) < 1000


def test_an_rm_whose_final_state_is_unreachable_is_loaded_with_a_warning(tmp_path: Path) -> None:
    cut = tmp_path / "cut.rm"  # uA only from u2, and nothing enters u2
    cut.write_text(_lines("u0 -> u1 : by", "u1 -> u3 : bg", "u2 -> uA : br"), encoding="utf-8")
    with pytest.warns(RMWarning) as caught:
        rm = load(cut)
    assert rm.n_states == 5 and len(caught) == 1
    assert str(caught[0].message) == (
        f"{cut}: the final state uA cannot be reached from the initial state u0 (it reaches "
        "only u0 u1 u3): no trace is a goal trace of this RM")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        load(tmp_path / save_a2(tmp_path))  # uA reachable: silent
    proc = subprocess.run([sys.executable, "-m", "deeprm.rm", "show", str(cut)], cwd=ROOT,
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and proc.stdout == to_text(rm)
    assert proc.stderr == (f"warning: {cut}: the final state uA cannot be reached from the "
                           "initial state u0 (it reaches only u0 u1 u3): no trace is a goal "
                           "trace of this RM\n")


def save_a2(folder: Path) -> str:
    save(A2, folder / "a2.json")
    return "a2.json"


def test_the_json_note_of_an_anytime_result_round_trips():
    """``"proven_minimal": false`` (an RM LearnRM could not prove minimal) is the JSON
    format's one optional key: written by ``to_json(rm, False)``, read back to the same RM,
    and checked to be a boolean."""
    from deeprm.rm import RMError, loads, to_json
    from deeprm.rm.library import task_rms

    rm = task_rms("rendezvous", 2)[1][0]
    noted = to_json(rm, proven_minimal=False)
    assert '"proven_minimal": false' in noted and '"proven_minimal"' not in to_json(rm)
    assert loads(noted, "json") == rm
    with pytest.raises(RMError, match="proven_minimal.*expected true or false"):
        loads(noted.replace("false", '"no"'), "json")
