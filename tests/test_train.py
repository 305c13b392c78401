"""train.py end to end: the run directory, determinism, kill -9 and --resume, bad input."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from deeprm.rm import load
from tests import train_cli
from tests.train_cli import LEARNT_RUN, ROOT, rows, train, train_here


def test_run_directory_layout(learnt_run):
    cfg = json.loads((learnt_run / "config.json").read_text())
    assert cfg["task"] == "rendezvous" and cfg["rm"] == "learnt" and cfg["run"]["steps"] == 1600
    table = rows(learnt_run)
    assert [r["step"] for r in table] == [400, 800, 1200, 1600]
    for r in table:
        assert {"step", "team_success", "team_steps", "rm_states", "loss"} <= r.keys()
        assert 0.0 <= r["team_success"] <= 1.0 and 1 <= r["team_steps"] <= 40
        assert len(r["rm_states"]) == 2
    assert table[-1]["loss"] is not None
    for agent in (1, 2):
        folder = learnt_run / "rms" / f"agent{agent}"
        stems = sorted({p.stem for p in folder.iterdir()})
        assert stems[0] == "rm0-step0"
        for stem in stems:
            rm = load(folder / f"{stem}.json")
            assert load(folder / f"{stem}.txt") == rm
            assert (folder / f"{stem}.dot").read_text().startswith("digraph")
    assert (learnt_run / "checkpoint.pt").exists()
    summary = json.loads((learnt_run / "summary.json").read_text())
    assert summary["steps"] == 1600


def test_the_last_line_sums_the_run_up(shared_learnt_run):
    last = (shared_learnt_run.parent / "learnt-run.stdout").read_text().splitlines()[-1]
    summary = json.loads((shared_learnt_run / "summary.json").read_text())
    steps = summary["final_team_steps"]
    assert last == (f"done: 1600 steps/agent, team success "
                    f"{summary['final_team_success']:.2f}, steps to goal {steps:.1f}, "
                    f"RM states {summary['rm_states']}, first success at step "
                    f"{summary['first_team_success_step']}; files in {shared_learnt_run}/")


def test_same_seed_same_metrics(learnt_run, tmp_path):
    """The shared run came from a fresh interpreter; these two run in this one."""
    again = tmp_path / "b"
    assert train_here(*LEARNT_RUN, "--out", str(again)) == 0
    assert (again / "metrics.jsonl").read_text() == (learnt_run / "metrics.jsonl").read_text()
    other = tmp_path / "c"
    assert train_here(*LEARNT_RUN, "--seed", "1", "--out", str(other)) == 0  # last flag wins
    assert (other / "metrics.jsonl").read_text() != (learnt_run / "metrics.jsonl").read_text()


@pytest.mark.parametrize("agent", ["deep", pytest.param("tabular", marks=pytest.mark.slow)])
def test_kill_and_resume_gives_the_same_result(request, tmp_path, agent):
    """SIGKILLed at step 1200, just after a checkpoint that holds a relearnt RM, then
    resumed: the metrics of the run never killed (for the deep agent the shared run, from a
    fresh interpreter; the tabular one's in this process). The killed run and the resume
    each run in a fresh interpreter."""
    # (seed 1 for the tabular agent: the seed on which it relearns before step 1200)
    common = [*LEARNT_RUN, "--agent", agent, *(["--seed", "1"] if agent == "tabular" else [])]
    if agent == "deep":
        whole = request.getfixturevalue("shared_learnt_run")
    else:
        whole = tmp_path / "whole"
        assert train_here(*common, "--out", str(whole)) == 0
    killed = tmp_path / "killed"
    proc = train(*common, "--checkpoint-minutes", "0", "--out", str(killed),
                 "--debug-kill-at", "1000", check=False)
    assert proc.returncode == -9  # SIGKILL, mid-run
    assert [r["step"] for r in rows(killed)] == [400, 800, 1200]
    relearnt = [int(p.stem.split("step")[1]) for p in (killed / "rms").glob("agent*/rm1-*.json")]
    assert relearnt and min(relearnt) < 1200  # the checkpoint holds a relearnt RM
    train("--resume", str(killed), "--no-progress")
    assert (killed / "metrics.jsonl").read_text() == (whole / "metrics.jsonl").read_text()


def test_bad_input_fails_cleanly(tmp_path):
    out = tmp_path / "x"
    proc = train("--task", "no-such-map", "--out", str(out), check=False)
    assert proc.returncode == 2 and "unknown map 'no-such-map'" in proc.stderr
    assert not out.exists()  # nothing half-written
    proc = train("--task", "rendezvous", "--gamma", "1.5", "--out", str(out), check=False)
    assert proc.returncode == 2 and "--gamma" in proc.stderr and not out.exists()
    proc = train("--resume", str(tmp_path / "nothing"), check=False)
    assert proc.returncode == 2 and "no config.json" in proc.stderr
    proc = train("--task", "rendezvous", "--rm", "magic", check=False)
    assert proc.returncode != 0 and "magic" in proc.stderr


def test_bad_input_fails_before_torch_loads(tmp_path):
    """train.py checks flags, map and run directory first: a typo costs a fraction of a
    second, not the seconds torch and TorchRL take to import."""
    code = ("import sys; sys.argv = ['train.py', '--task', 'no-such-map', '--out', sys.argv[1]]; "
            "import runpy\ntry:\n runpy.run_path('train.py', run_name='__main__')\n"
            "except SystemExit as e:\n print(e.code, 'torch' in sys.modules)")
    proc = subprocess.run([sys.executable, "-c", code, str(tmp_path / "x")], cwd=ROOT,
                          capture_output=True, text=True, timeout=120)
    assert proc.stdout.split() == ["2", "False"], proc.stdout + proc.stderr


def test_device_cuda_without_a_gpu_fails_cleanly(tmp_path, capsys):
    import torch

    if torch.cuda.is_available():
        pytest.skip("a CUDA device is present")
    out = tmp_path / "x"
    assert train_here("--task", "rendezvous", "--device", "cuda", "--out", str(out)) == 2
    err = capsys.readouterr().err
    assert "--device cuda: no CUDA device" in err and "Traceback" not in err
    assert not out.exists()


def test_existing_run_is_not_overwritten(learnt_run):
    proc = train("--task", "rendezvous", "--out", str(learnt_run), check=False)
    assert proc.returncode == 2 and "--resume" in proc.stderr
    assert len(rows(learnt_run)) == 4


def test_task_starts_from_its_preset():
    from deeprm.config import Config

    cli = train_cli.cli()
    assert cli.parse(["--task", "three-buttons"]).induction.necessary_events == "all"
    assert cli.parse(["--task=three-buttons", "--necessary-events", "off"]
                     ).induction.necessary_events == "off"
    big = cli.parse(["--task", "three-buttons-50", "--seed", "3"])
    assert (big.run.steps, big.env.max_steps, big.run.seed) == (3_000_000, 5_000, 3)
    assert cli.parse(["--task", "rendezvous"]) == Config(task="rendezvous")
    assert cli.parse(["--preset", "demo"]).run.steps == 30_000


def test_a_run_directory_has_one_writer(learnt_run):
    from deeprm.training import rundir

    held = rundir.lock(learnt_run)  # as a second process still writing the run would
    try:
        proc = train("--resume", str(learnt_run), check=False)
        assert proc.returncode == 2 and "being written by another process" in proc.stderr
        proc = train("--task", "rendezvous", "--out", str(learnt_run), "--overwrite",
                     check=False)
        assert proc.returncode == 2 and (learnt_run / "metrics.jsonl").exists()
    finally:
        held.close()


def test_every_flag_has_its_help():
    """Each field of Config and of its sections carries a docstring (tyro prints it in
    ``train.py --help``), and every flat name is unique across sections."""
    import ast
    import inspect

    from deeprm import config

    classes = [n for n in ast.parse(inspect.getsource(config)).body
               if isinstance(n, ast.ClassDef) and n.name.endswith("Config")]
    assert {c.name for c in classes} >= {"Config", "EnvConfig", "LearnerConfig",
                                          "InductionConfig", "EvalConfig", "RunConfig"}
    bare, names = [], []
    for cls in classes:
        body = cls.body
        for stmt, after in zip(body, body[1:] + [None], strict=True):
            if isinstance(stmt, ast.AnnAssign):
                names.append(stmt.target.id)
                if not (isinstance(after, ast.Expr) and isinstance(after.value, ast.Constant)
                        and isinstance(after.value.value, str)):
                    bare.append(f"{cls.name}.{stmt.target.id}")
    assert bare == []
    assert len(names) == len(set(names))


def test_flat_names_reach_every_section():
    from deeprm.config import Config, ConfigError

    cfg = Config.make(task="three-buttons", n_envs=8, lr=0.01, max_rm_states=5,
                      eval_every=100, seed=3)
    assert (cfg.env.n_envs, cfg.learner.lr, cfg.induction.max_rm_states,
            cfg.evaluation.eval_every, cfg.run.seed) == (8, 0.01, 5, 100, 3)
    assert cfg.flat()["n_envs"] == 8 and cfg.replace(n_envs=2).env.n_envs == 2
    assert Config.from_json(cfg.to_json()) == cfg
    flat = json.dumps({k: str(v) if k == "out" and v else v for k, v in cfg.flat().items()})
    assert Config.from_json(flat) == cfg  # a flat config.json (an older run) reads the same
    with pytest.raises(ConfigError, match="unknown setting 'n_env'"):
        cfg.replace(n_env=3)
