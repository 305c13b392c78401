"""The command line, ``python -m deeprm.rm``."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from deeprm.rm import save, to_json, to_text
from deeprm.rm.__main__ import main
from deeprm.rm.library import DATA_DIR, three_buttons_global, three_buttons_local

GLOBAL = str(DATA_DIR / "three-buttons" / "global.json")
A2 = str(DATA_DIR / "three-buttons" / "agent2.json")


def test_show(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["show", GLOBAL]) == 0
    assert capsys.readouterr().out == to_text(three_buttons_global())
    assert main(["show", A2, "--json"]) == 0
    assert capsys.readouterr().out == to_json(three_buttons_local(1))
    assert main(["show", A2, "--dot"]) == 0
    assert '"uA" [shape=doublecircle]' in capsys.readouterr().out


def test_project(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["project", GLOBAL, "--props", "by, br,g"]) == 0
    assert capsys.readouterr().out == to_text(three_buttons_local(0))
    assert main(["project", GLOBAL, "--props", "by,br,g", "--json"]) == 0
    assert capsys.readouterr().out == to_json(three_buttons_local(0))


def test_equiv(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    text_copy = tmp_path / "global.rm"
    save(three_buttons_global(), text_copy)
    assert main(["equiv", GLOBAL, str(text_copy)]) == 0
    assert capsys.readouterr().out == "equivalent\n"
    assert main(["equiv", A2, GLOBAL, "--labels", "events"]) == 1
    out = capsys.readouterr().out
    assert (
        out == f"not equivalent: [{{by}}, {{bg}}, {{a2br}}, {{br}}] is a goal trace of {A2} only\n"
    )


def test_bad_input_is_one_line_and_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "bad.rm"
    bad.write_text("propositions: a\nstates: u0 uA\ninitial: u0\nfinal: uA\nu0 -> u9 : a\n")
    assert main(["equiv", str(bad), GLOBAL]) == 2
    err = capsys.readouterr().err
    assert err == f"error: {bad}:5: unknown state 'u9' (states: u0 uA)\n"
    assert main(["project", GLOBAL, "--props", "by,bt"]) == 2
    assert "unknown proposition 'bt'" in capsys.readouterr().err


def test_subprocess() -> None:
    run = subprocess.run(
        [sys.executable, "-m", "deeprm.rm", "show", "missing.json"], capture_output=True, text=True
    )
    assert run.returncode == 2
    assert run.stderr == "error: missing.json: cannot read: No such file or directory\n"
    helped = subprocess.run(
        [sys.executable, "-m", "deeprm.rm", "--help"], capture_output=True, text=True
    )
    assert helped.returncode == 0
    assert "show" in helped.stdout and "project" in helped.stdout and "equiv" in helped.stdout
