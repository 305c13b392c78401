"""``python -m deeprm.envs``: show, optimal, play (text and JSON), and its error messages."""

import json

import pytest

from deeprm.envs.__main__ import main
from deeprm.envs.play import SCRIPTS


def run(capsys, *argv):
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def test_show_draws_the_map(capsys):
    code, out, _ = run(capsys, "show", "three-buttons")
    assert code == 0
    assert "1 . Y # . 2 . # 3 ." in out and ". . . . . r r r r G" in out


def test_optimal(capsys):
    assert run(capsys, "optimal", "rendezvous-10")[:2] == (0, "21\n")
    assert run(capsys, "optimal", "rendezvous", "--method", "bfs")[:2] == (0, "16\n")


def test_play_json_matches_the_issue_schema(capsys):
    code, out, err = run(capsys, "play", "three-buttons", "--actions",
                         str(SCRIPTS / "three-buttons-17.actions"), "--no-slip", "--json")
    rows = [json.loads(line) for line in out.splitlines()]
    assert code == 0 and len(rows) == 17
    assert rows[1] == {"t": 2, "positions": [[0, 2], [1, 6], [1, 9]], "label": ["by"]}
    assert rows[-1]["label"] == ["g"] and "done at step 17" in err


def test_play_isolated(tmp_path, capsys):
    actions = tmp_path / "a.txt"
    actions.write_text("down\n" * 3 + "right\n" * 4 + "none\n" * 40)
    code, out, _ = run(capsys, "play", "rendezvous", "--actions", str(actions), "--isolated",
                       "1", "--no-slip", "--seed", "0")
    assert code == 0
    assert "{r1}" in out.splitlines()[6] and "{r}" in out  # arrives at step 7, then R (p=0.3)


@pytest.mark.parametrize("text, message", [
    ("up up up\nup up\n", "a.txt:2: expected 3 action(s)"),
    ("up up jump\n", "a.txt:1: unknown action 'jump'"),
    ("# nothing\n", "no actions found"),
])
def test_bad_actions_files(tmp_path, capsys, text, message):
    f = tmp_path / "a.txt"
    f.write_text(text)
    code, _, err = run(capsys, "play", "three-buttons", "--actions", str(f))
    assert code == 2 and message in err and "Traceback" not in err


def test_bad_map_and_agent(tmp_path, capsys):
    code, _, err = run(capsys, "show", "no-such-map")
    assert code == 2 and "three-buttons" in err  # lists the named maps
    f = tmp_path / "a.txt"
    f.write_text("up\n")
    code, _, err = run(capsys, "play", "three-buttons", "--actions", str(f), "--isolated", "4")
    assert code == 2 and "A1..A3" in err
