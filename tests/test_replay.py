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
