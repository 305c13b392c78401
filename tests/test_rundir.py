"""Run directories that lose nothing and let nobody in: a folder that is not a run is never
cleared, checkpoints load as plain data only, a run is resumable from its first evaluation
(or restarted when it had none), a resumed config is checked, impossible resources are
refused before anything is written, and kill -9 anywhere resumes to the same metrics."""

from __future__ import annotations

import io
import json
import os
import pickle
import random
import signal
import subprocess
import sys
import time

import pytest

from deeprm.config import Config
from deeprm.jsonl import JsonlError, read_jsonl
from tests.train_cli import LEARNT_RUN, ROOT, rows, train, train_here

TINY = ["--task", "rendezvous", "--rm", "provided", "--steps", "400", "--eval-every", "200",
        "--eval-episodes", "1", "--eval-max-steps", "20", "--learning-starts", "100",
        "--no-progress", "--rerun", "off"]


def _error(capsys) -> str:
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return err


# -- 1: a folder that is not a run ----------------------------------------------------------
def test_a_folder_that_is_not_a_run_is_never_cleared(tmp_path, capsys):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "thesis.tex").write_text("years of work")
    assert train_here(*TINY, "--out", str(mine)) == 2
    err = _error(capsys)
    assert "is not a run directory" in err and "--overwrite" in err
    assert sorted(p.name for p in mine.iterdir()) == ["thesis.tex"]
    # --overwrite writes the run beside the user's file, which stays
    assert train_here(*TINY, "--out", str(mine), "--overwrite") == 0
    assert (mine / "thesis.tex").read_text() == "years of work"
    assert [r["step"] for r in rows(mine)] == [200, 400]
    # and replacing that run again keeps the file too
    assert train_here(*TINY, "--out", str(mine), "--overwrite", "--seed", "3") == 0
    assert (mine / "thesis.tex").read_text() == "years of work"


def test_out_that_is_a_file_is_refused(tmp_path, capsys):
    path = tmp_path / "notes.txt"
    path.write_text("x")
    assert train_here(*TINY, "--out", str(path)) == 2
    assert "not a folder" in _error(capsys) and path.read_text() == "x"


# -- 2: checkpoints are data, never code -----------------------------------------------------
class _Evil:
    def __init__(self, marker: str) -> None:
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def _run_without_checkpoint(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    cfg = train_cli_config(run)
    (run / "config.json").write_text(cfg.to_json())
    return run


def train_cli_config(run):
    return Config.make(task="rendezvous", rm="provided", steps=400, eval_every=200,
                       eval_episodes=1, eval_max_steps=20, learning_starts=100,
                       progress=False, rerun="off", out=run)


@pytest.mark.parametrize("content", ["evil", "empty", "truncated", "random", "foreign"])
def test_a_bad_checkpoint_is_one_clear_error_and_runs_no_code(tmp_path, capsys, content):
    import torch

    run = _run_without_checkpoint(tmp_path)
    marker = tmp_path / "pwned"
    buf = io.BytesIO()
    torch.save({"x": torch.zeros(3)}, buf)
    data = {"evil": pickle.dumps({"state": _Evil(str(marker))}),
            "empty": b"",
            "truncated": buf.getvalue()[: len(buf.getvalue()) // 2],
            "random": random.Random(0).randbytes(4096),
            "foreign": buf.getvalue()}[content]
    (run / "checkpoint.pt").write_bytes(data)
    assert train_here("--resume", str(run)) == 2
    err = _error(capsys)
    assert f"{run / 'checkpoint.pt'}: " in err and "checkpoint" in err
    assert not marker.exists()  # no code from the file ran
    assert (run / "checkpoint.pt").read_bytes() == data  # and nothing was replaced


# -- 3: resumable from the first minute ------------------------------------------------------
def test_a_run_is_checkpointed_at_its_first_evaluation(tmp_path):
    run = tmp_path / "r"
    proc = train(*TINY, "--steps", "2000", "--out", str(run), "--debug-kill-at", "200",
                 check=False)
    assert proc.returncode == -9  # killed at its first evaluation (default: 5-minute clock)
    assert (run / "checkpoint.pt").exists()
    train("--resume", str(run))
    assert [r["step"] for r in rows(run)][:2] == [200, 400]


def test_a_run_without_a_checkpoint_resumes_from_the_start(tmp_path):
    """config.json but no checkpoint (killed before its first evaluation): --resume runs it
    from step 0, to the metrics of a run never killed; a torn metrics line is no obstacle."""
    whole = tmp_path / "whole"
    assert train_here(*TINY, "--out", str(whole)) == 0
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.json").write_text(train_cli_config(run).to_json())
    (run / "metrics.jsonl").write_text('{"step": 200, "team_suc')  # torn by a kill
    assert train_here("--resume", str(run)) == 0
    assert (run / "metrics.jsonl").read_text() == (whole / "metrics.jsonl").read_text()


def test_read_jsonl_drops_only_a_torn_last_line(tmp_path):
    path = tmp_path / "m.jsonl"
    path.write_text('{"step": 1}\n{"step": 2}\n{"step"')
    assert read_jsonl(path) == [{"step": 1}, {"step": 2}]
    path.write_text('{"step": 1}\n{"ste\n{"step": 3}\n')
    with pytest.raises(JsonlError, match=r"m.jsonl:2: not a JSON row"):
        read_jsonl(path)


def test_ctrl_c_at_start_leaves_no_half_made_run(tmp_path):
    run = tmp_path / "r"
    proc = subprocess.Popen([sys.executable, str(ROOT / "train.py"), *TINY, "--steps",
                             "1000000", "--eval-every", "500000", "--out", str(run)],
                            cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 60
    while not (run / "config.json").exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    assert (run / "config.json").exists()
    proc.send_signal(signal.SIGINT)
    proc.wait(timeout=60)
    assert proc.returncode != 0 and not run.exists()


# -- 4: a resumed run's config is checked ---------------------------------------------------
def _with(cfg: dict, name: str, value: object) -> dict:
    """config.json's data with one setting (by its flat name) replaced, in its section."""
    section = Config.section_of()[name]
    if section is None:
        return {**cfg, name: value}
    return {**cfg, section: {**cfg[section], name: value}}


def test_a_bad_saved_config_is_refused_on_resume(learnt_run, capsys):
    path = learnt_run / "config.json"
    cfg = json.loads(path.read_text())
    for (name, value), message in [(("steps", -5), "--steps must be >= 1"),
                                   (("steps", "many"), "'steps' must be an integer"),
                                   (("gamma", None), "'gamma' must be a number"),
                                   (("rm", "magic"), "'rm' must be one of")]:
        path.write_text(json.dumps(_with(cfg, name, value)))
        assert train_here("--resume", str(learnt_run)) == 2
        err = _error(capsys)
        assert str(path) in err and message in err, err
    path.write_text("[1, 2")
    assert train_here("--resume", str(learnt_run)) == 2
    assert f"{path}:1: not valid JSON" in _error(capsys)
    path.write_text(json.dumps({**cfg, "steps": 5}))  # twice: in "run" and at the top
    assert train_here("--resume", str(learnt_run)) == 2
    assert "'steps' is given twice" in _error(capsys)
    path.write_text(json.dumps(_with(cfg, "n_envs", cfg["env"]["n_envs"] * 2)))
    assert train_here("--resume", str(learnt_run)) == 2
    err = _error(capsys)
    assert "no longer matches the run's checkpoint" in err and "n_envs" in err


def test_resume_refuses_flags_it_would_ignore(learnt_run, capsys):
    assert train_here("--resume", str(learnt_run), "--lr", "0.5") == 2
    err = _error(capsys)
    assert "--lr cannot change a run in progress" in err and "--steps" in err


def test_resume_with_steps_continues_the_run(tmp_path):
    """A finished 400-step run continued to 600 steps: the metrics of a 600-step run."""
    whole = tmp_path / "whole"
    assert train_here(*TINY, "--steps", "600", "--out", str(whole)) == 0
    run = tmp_path / "run"
    assert train_here(*TINY, "--out", str(run)) == 0
    assert train_here("--resume", str(run), "--steps", "600") == 0
    assert (run / "metrics.jsonl").read_text() == (whole / "metrics.jsonl").read_text()
    assert json.loads((run / "config.json").read_text())["run"]["steps"] == 600
    assert json.loads((run / "summary.json").read_text())["steps"] == 600
    assert train_here("--resume", str(run), "--steps", "200") == 2  # already past it


# -- 7: impossible resources -----------------------------------------------------------------
@pytest.mark.parametrize(("flags", "message"), [
    (["--threads", "100000"], "--threads 100000: this machine has"),
    (["--buffer-size", "10000000000"], "--buffer-size 10000000000: 2 agents' replays need"),
    (["--lr", "nan"], "--lr must be a finite number"),
    (["--slip", "inf"], "--slip must be a finite number"),
])
def test_impossible_settings_are_refused_before_anything_is_written(tmp_path, capsys, flags,
                                                                    message):
    out = tmp_path / "r"
    assert train_here(*TINY, *flags, "--out", str(out)) == 2
    assert message in _error(capsys)
    assert not out.exists()


# -- kill -9 anywhere, then --resume ---------------------------------------------------------
def _killed_then_resumed(tmp_path, extra: list[str], env: dict[str, str]) -> str:
    run = tmp_path / "killed"
    proc = subprocess.run([sys.executable, str(ROOT / "train.py"), *LEARNT_RUN, *extra,
                           "--out", str(run)], cwd=ROOT, capture_output=True, text=True,
                          timeout=600, env={**os.environ, **env})
    assert proc.returncode == -9, proc.stderr[-2000:]
    train("--resume", str(run), "--no-progress")
    return (run / "metrics.jsonl").read_text()


@pytest.mark.slow
@pytest.mark.parametrize(("extra", "env"), [
    (["--checkpoint-minutes", "0"], {"DEEPRM_KILL": "relearn:1"}),  # during a relearn
    (["--checkpoint-minutes", "0"], {"DEEPRM_KILL": "checkpoint:2"}),  # half a checkpoint
    (["--eval-every", "1600"], {"DEEPRM_KILL": "relearn:1"}),  # before the first checkpoint
], ids=["relearn", "checkpoint-write", "before-first-checkpoint"])
def test_kill_at_a_fault_point_then_resume_gives_the_same_metrics(shared_learnt_run, tmp_path,
                                                                  extra, env):
    if "--eval-every" in extra:
        whole = tmp_path / "whole"
        assert train_here(*LEARNT_RUN, *extra, "--out", str(whole)) == 0
    else:
        whole = shared_learnt_run
    assert _killed_then_resumed(tmp_path, extra, env) == (whole / "metrics.jsonl").read_text()


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_kill_at_a_random_moment_then_resume_gives_the_same_metrics(shared_learnt_run,
                                                                    tmp_path, seed):
    run = tmp_path / "killed"
    proc = subprocess.Popen([sys.executable, str(ROOT / "train.py"), *LEARNT_RUN,
                             "--checkpoint-minutes", "0", "--out", str(run)], cwd=ROOT,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    while not (run / "config.json").exists() and proc.poll() is None:
        time.sleep(0.02)
    time.sleep(random.Random(seed).uniform(0.5, 6.0))
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=60)
    train("--resume", str(run), "--no-progress")
    assert (run / "metrics.jsonl").read_text() == \
        (shared_learnt_run / "metrics.jsonl").read_text()
