"""python -m deeprm.replay: a run's last evaluation episode as a PNG strip or a GIF."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from PIL import Image

from deeprm.config import Config
from deeprm.replay import COLUMNS, DPI, PANEL_IN, TITLE_IN, frames, grid_shape, main
from tests.test_recording import three_buttons_episode

ROOT = Path(__file__).resolve().parents[1]
PANEL_W, PANEL_H = round(PANEL_IN * DPI), round((PANEL_IN + TITLE_IN) * DPI)


@pytest.fixture
def run_dir(tmp_path) -> Path:
    """A run directory holding a 15-step ThreeButtons episode."""
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.json").write_text(Config(task="three-buttons").to_json())
    (run / "last_eval.json").write_text(json.dumps(three_buttons_episode(15)))
    return run


def test_frames_keep_the_last_step_and_at_most_12_panels():
    assert frames(15) == [0, 2, 4, 6, 8, 10, 12, 14, 15]
    assert frames(15, 5) == [0, 5, 10, 15] and frames(15, 1) == list(range(16))
    assert frames(0) == [0] and frames(11) == list(range(12))
    assert all(len(frames(n)) <= 12 and frames(n)[-1] == n for n in range(1, 2000, 7))
    assert grid_shape(9) == (3, COLUMNS) and grid_shape(2) == (1, 2)


def test_default_png_strip(run_dir, capsys):
    assert main([str(run_dir)]) == 0
    out = run_dir / "replay.png"
    assert f"wrote {out}" in capsys.readouterr().out
    rows, cols = grid_shape(len(frames(15)))  # 9 panels: 3 rows of 4
    assert Image.open(out).size == (cols * PANEL_W, rows * PANEL_H) == (1200, 1080)


def test_png_every_k(run_dir, tmp_path):
    out = tmp_path / "strip.png"
    assert main([str(run_dir), "--out", str(out), "--every", "5"]) == 0  # t = 0, 5, 10, 15
    assert Image.open(out).size == (4 * PANEL_W, PANEL_H)


def test_gif_has_one_frame_per_step(run_dir, tmp_path):
    out = tmp_path / "ep.gif"
    assert main([str(run_dir), "--out", str(out), "--every", "3"]) == 0
    gif = Image.open(out)
    assert gif.n_frames == len([0, 3, 6, 9, 12, 15]) and gif.size == (PANEL_W, PANEL_H)
    assert main([str(run_dir), "--out", str(out)]) == 0
    assert Image.open(out).n_frames == 16  # every step by default


def test_bad_paths_exit_2(tmp_path, capsys):
    missing = tmp_path / "nope"
    assert main([str(missing)]) == 2
    assert f"no such run directory: {missing}" in capsys.readouterr().err
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main([str(empty)]) == 2
    assert f"{empty / 'last_eval.json'} not found" in capsys.readouterr().err
    (empty / "last_eval.json").write_text(json.dumps(three_buttons_episode(3)))
    assert main([str(empty), "--out", str(tmp_path / "x.jpg")]) == 2
    assert "--out must end in .png or .gif" in capsys.readouterr().err
    assert main([str(empty), "--every", "0"]) == 2
    assert "--every must be >= 1" in capsys.readouterr().err
    assert main([str(empty)]) == 0  # no config.json: the task comes from the episode
    assert (empty / "replay.png").is_file()
    proc = subprocess.run([sys.executable, "-m", "deeprm.replay", str(missing)], cwd=ROOT,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and str(missing) in proc.stderr and not proc.stdout


def _broken(**changes: object) -> bytes:
    episode = {**three_buttons_episode(3), **changes}
    return json.dumps({k: v for k, v in episode.items() if v is not None}).encode()


BAD_EPISODES = [  # (last_eval.json's content, the error after its path)
    (b"[]", "expected a JSON object (an episode)"),
    (b"[" * 100_000 + b"]" * 100_000, "invalid JSON (nested too deeply)"),
    (b'{"step": 1' + b"0" * 5000 + b"}", "invalid JSON (Exceeds the limit"),
    (b'{"task": "three-buttons\xe9"}', "not UTF-8 text (byte 0xe9 at offset 23)"),
    (_broken(task=5), "the task must be a map name, got int"),
    (_broken(task="four-buttons"), "task 'four-buttons': unknown map 'four-buttons'"),
    (_broken(positions=[[[0, 0], [0, 5], [0, 10]]] * 4), "positions must be a list of steps"),
    (_broken(positions=[[[0, 0], [0, 5]]] * 4), "positions must be a list of steps"),
    (_broken(rm_states=[[0, 0, 9]] * 4), "rm_states must hold, for each of the 4 steps"),
    (_broken(rms=[{"states": []}] * 3), "rms must be a list of RMs"),
    (_broken(labels=[[1]] * 4), "labels must be a list of steps"),
    (_broken(flags=[[True]] * 4), "flags must be a list of steps"),
]


@pytest.mark.parametrize("content, message", BAD_EPISODES)
def test_bad_episode_files_are_one_error_naming_the_file(tmp_path, capsys, content, message):
    (tmp_path / "last_eval.json").write_bytes(content)
    assert main([str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"replay: error: {tmp_path / 'last_eval.json'}: {message}"), err
    assert err.count("\n") == 1 and not (tmp_path / "replay.png").exists()
