"""deeprm.experiments: the sweep runner (local, Ray), resuming, figures and tables."""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from deeprm.experiments import figures, paper, report, scale
from deeprm.experiments.__main__ import main as cli
from deeprm.experiments.runner import RAY_HINT, Job, parse_overrides, run_grid, run_job
from tests.train_cli import ROOT, train

TINY = {"steps": 800, "eval_every": 400, "eval_episodes": 2, "eval_max_steps": 40,
        "learning_starts": 100}


def summary(run_dir: Path) -> dict:
    return json.loads((run_dir / "summary.json").read_text())


def test_local_backend_runs_then_skips(tmp_path):
    short = {**TINY, "steps": 400}  # what is tested is the runner, not the training
    jobs = [Job("rendezvous", "provided", s, overrides=short) for s in (0, 1)]
    lines: list[str] = []
    first = run_grid(jobs, tmp_path, "local", n_jobs=2, echo=lines.append)
    assert sorted(r.status for r in first) == ["trained", "trained"]
    dirs = [tmp_path / f"rendezvous-provided-deep-s{s}" for s in (0, 1)]
    assert {r.run_dir for r in first} == {str(d) for d in dirs}
    for d in dirs:
        assert summary(d)["steps"] == 400
    assert len(lines) == 3 and lines[-1].startswith("2 runs") and "2 trained" in lines[-1]
    mtimes = {d: (d / "metrics.jsonl").stat().st_mtime_ns for d in dirs}
    again = run_grid(jobs, tmp_path, "local", n_jobs=2, echo=lambda s: None)
    assert [r.status for r in again] == ["skipped", "skipped"]
    assert {d: (d / "metrics.jsonl").stat().st_mtime_ns for d in dirs} == mtimes
    # another budget for a finished run: kept, with a note saying so
    other = run_grid([Job("rendezvous", "provided", 0, overrides={**TINY, "steps": 1200})],
                     tmp_path, echo=lambda s: None)
    assert other[0].status == "skipped" and "steps=400" in other[0].note


@pytest.mark.slow  # a SIGKILLed subprocess run, then resumed (train.py's own test is fast)
def test_killed_run_is_resumed_and_unstarted_restarted(tmp_path):
    overrides = {**TINY, "steps": 1200}
    killed = tmp_path / "rendezvous-provided-deep-s1"
    args = ["--task", "rendezvous", "--rm", "provided", "--seed", "1", "--out", str(killed),
            "--no-progress", "--checkpoint-minutes", "0", "--debug-kill-at", "800",
            *[f"--{k.replace('_', '-')}={v}" for k, v in overrides.items()]]
    proc = train(*args, check=False)
    assert proc.returncode == -9, proc.stderr[-2000:]
    assert (killed / "checkpoint.pt").exists() and not (killed / "summary.json").exists()
    fresh = Job("rendezvous", "learnt", 2, overrides=TINY)
    fresh.run_dir(tmp_path).mkdir()
    (fresh.run_dir(tmp_path) / "config.json").write_text(fresh.config(tmp_path).to_json())
    jobs = [Job("rendezvous", "provided", 1, overrides=overrides), fresh]
    results = {Path(r.run_dir).name: r for r in run_grid(jobs, tmp_path, n_jobs=2,
                                                         echo=lambda s: None)}
    assert results[killed.name].status == "resumed"
    assert results[fresh.run_dir(tmp_path).name].status == "restarted"
    assert summary(killed)["steps"] == 1200
    rows = report.read_jsonl(killed / "metrics.jsonl")
    assert [r["step"] for r in rows] == [400, 800, 1200]
    assert "resuming" in (killed / "train.log").read_text()
    assert summary(fresh.run_dir(tmp_path))["steps"] == 800


def test_failed_runs_are_reported_not_raised(tmp_path):
    res = run_grid([Job("rendezvous", "provided", 0, overrides={**TINY, "lr": -1.0})],
                   tmp_path, n_jobs=1, echo=lambda s: None)
    assert res[0].status == "failed" and "--lr must be positive" in res[0].error
    assert not (tmp_path / "rendezvous-provided-deep-s0").exists()
    res = run_job(Job("no-such-map", "provided", 0, overrides=TINY), tmp_path)  # in a worker
    assert res.status == "failed" and "unknown map" in res.error
    assert "Traceback" in (tmp_path / "no-such-map-provided-deep-s0" / "train.log").read_text()


@pytest.mark.skipif(importlib.util.find_spec("ray") is None,
                    reason="ray is not installed (pip install 'deeprm[ray]')")
@pytest.mark.slow  # starts a local Ray cluster
def test_ray_backend(tmp_path):
    jobs = [Job("three-buttons", "provided", 0, overrides=TINY)]
    res = run_grid(jobs, tmp_path, "ray", n_jobs=1, echo=lambda s: None)
    assert [r.status for r in res] == ["trained"]
    assert summary(tmp_path / "three-buttons-provided-deep-s0")["steps"] == 800


def test_ray_missing_names_the_extra(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    with pytest.raises(RuntimeError, match=r"pip install 'deeprm\[ray\]'"):
        run_grid([Job("rendezvous", "provided", 0)], tmp_path, "ray", echo=lambda s: None)
    assert "deeprm[ray]" in RAY_HINT


def fake_run(d: Path, success: list[float], steps: list[float], walls: list[float],
             rm_states: list[int], every: int = 2000, calls: int = 0) -> None:
    d.mkdir(parents=True)
    at = [every * (k + 1) for k in range(len(success))]
    metrics = [{"step": s, "team_success": x, "team_steps": y, "rm_states": rm_states,
                "inducer_calls": [calls] * len(rm_states)}
               for s, x, y in zip(at, success, steps, strict=True)]
    timing = [{"step": s, "wall_s": w, "steps_per_s": 0.0,
               "inducer_seconds": [0.5 * calls] * len(rm_states)}
              for s, w in zip(at, walls, strict=True)]
    (d / "metrics.jsonl").write_text("".join(json.dumps(r) + "\n" for r in metrics))
    (d / "timing.jsonl").write_text("".join(json.dumps(r) + "\n" for r in timing))
    (d / "summary.json").write_text(json.dumps(
        {"inducer_seconds": [0.5 * calls] * len(rm_states)}))


def test_t_quantile_and_mean_ci():
    for df, t in ((1, 12.7062), (2, 4.3027), (4, 2.7764), (30, 2.0423)):
        assert figures.t_quantile(0.975, df) == pytest.approx(t, abs=1e-3)
    mean, lo, hi = figures.mean_ci(np.array([[100.0, 20.0], [80.0, 18.0], [60.0, 16.0]]))
    # by hand: mean 80, s = 20, t(0.975, 2) = 4.302653, half = 4.302653 * 20 / sqrt(3)
    assert mean == pytest.approx([80.0, 18.0])
    assert hi - mean == pytest.approx([49.6828, 4.96828], rel=1e-4)
    assert mean - lo == pytest.approx(hi - mean)


def test_figure_on_synthetic_runs(tmp_path):
    values = {"provided": [[100.0, 20.0], [80.0, 18.0], [60.0, 16.0]],
              "learnt": [[40.0, 40.0], [40.0, 30.0], [40.0, 20.0]]}
    for mode, per_seed in values.items():
        for s, steps in enumerate(per_seed):
            fake_run(tmp_path / f"rendezvous-{mode}-deep-s{s}",
                     [float(y < 40) for y in steps], steps, [1.0, 2.0], [4, 4])
    curves = {m: figures.load_curves(paper.run_dirs(tmp_path, "rendezvous", m, [0, 1, 2]))
              for m in values}
    assert list(curves["provided"][0]) == [2000.0, 4000.0]
    path = tmp_path / "figures" / "fig6-rendezvous.png"
    drawn = figures.plot_task(curves, "Rendezvous", path, optimum=16)
    assert path.stat().st_size > 10_000 and path.with_suffix(".pdf").exists()
    mean, lo, hi = drawn["provided"]["team_steps"]
    assert mean == pytest.approx([80.0, 18.0])
    assert hi == pytest.approx([80 + 49.6828, 18 + 4.96828], rel=1e-4)
    mean, lo, hi = drawn["learnt"]["reward"]  # successes [0, 1, 1] at the second point
    assert mean == pytest.approx([0.0, 2 / 3])
    assert hi[1] - mean[1] == pytest.approx(4.302653 * np.std([0, 1, 1], ddof=1) / 3**0.5,
                                            rel=1e-4)


def test_results_table_rows(tmp_path):
    out = tmp_path
    fake_run(out / "rendezvous-provided-deep-s0", [0, 1, 1], [40, 17, 17], [10, 20, 30], [4, 4])
    # seed 1 was resumed: timing restarts at 0 (cumulative walls 10, 16, 26)
    fake_run(out / "rendezvous-provided-deep-s1", [0, 0, 1], [40, 40, 18], [10, 6, 16], [4, 4])
    fake_run(out / "rendezvous-provided-deep-s2", [0, 0, 0], [40, 40, 40], [10, 20, 30], [4, 4])
    fake_run(out / "rendezvous-learnt-deep-s0", [0, 1], [40, 16], [5, 8], [3, 4], calls=2)
    (out / "rendezvous-global-deep-s0").mkdir()
    (out / "rendezvous-global-deep-s0" / "train.log").write_text("Traceback\nRMError: a|b\n")
    (out / paper.SWEEPS).write_text(json.dumps(
        {"elapsed_s": 77.0, "jobs": 4, "backend": "local"}) + "\n")
    text = paper.results_table(out, ["rendezvous"], ["provided", "learnt", "none"], [0, 1, 2])
    assert ("| rendezvous | provided | 2/3 | 5,000 | 23 s | 0.67 | 18.0 (16) | 4/4 "
            "| 0 / 0.00 s | 200 |") in text
    assert "| rendezvous | learnt | 1/1 | 4,000 | 8 s | 1.00 | 16.0 (16) | 3/4 | 4 / 2.00 s" in text
    assert "| rendezvous | none |" not in text
    assert "| rendezvous | global | failed: rendezvous-global-deep-s0: RMError: a/b" in text
    assert "94 s summed over the 4 runs" in text and "77 s elapsed" in text


def test_rm_drawings(tmp_path):
    from deeprm.rm import save
    from deeprm.rm.library import task_rms

    _, local = task_rms("three-buttons", 3)
    run = tmp_path / "three-buttons-learnt-deep-s0" / "rms" / "agent2"
    run.mkdir(parents=True)
    save(local[0], run / "rm0-step0.json")
    save(local[1], run / "rm10-step900.json")
    save(local[2], run / "rm9-step800.json")
    assert figures.final_rm_path(run.parents[1], 2).name == "rm10-step900.json"
    assert figures.layers(local[1])["uA"] == (4, 0)
    files = figures.write_rm_pair(run / "rm10-step900.json", local[1], "tb-agent2",
                                  tmp_path / "rms")
    assert [f.name for f in files] == ["tb-agent2-learnt.dot", "tb-agent2-learnt.png",
                                       "tb-agent2-paper.dot", "tb-agent2-paper.png"]
    assert files[0].read_text() == files[2].read_text().replace("paper", "learnt")
    assert all(f.stat().st_size > 0 for f in files)


def test_paper_grid():
    jobs = paper.paper_jobs(["three-buttons", "rendezvous"], list(paper.MODES), [0, 1, 2])
    assert len(jobs) == 2 * (3 * 3 + 1)
    assert [j.mode for j in jobs if j.seed != 0] == ["provided", "provided", "learnt",
                                                     "learnt", "none", "none"] * 2
    assert [(j.task, j.seed) for j in jobs if j.mode == "global"] == [("three-buttons", 0),
                                                                      ("rendezvous", 0)]
    cfg = jobs[0].config(Path("runs/bench"))
    assert (cfg.run.steps, cfg.evaluation.eval_every, cfg.env.n_envs) == (50_000, 2_000, 4)
    assert jobs[-1].config(Path("x")).run.steps == 40_000
    assert str(jobs[0].run_dir(Path("runs/bench"))) == "runs/bench/three-buttons-provided-deep-s0"
    assert parse_overrides(["eval_episodes=2", "double=true", "task=x"]) == {
        "eval_episodes": 2, "double": True, "task": "x"}
    with pytest.raises(ValueError, match="Config field"):
        parse_overrides(["nope=1"])


def test_scale_configs():
    big = scale.scale_overrides("three-buttons-50")
    assert big["steps"] == 3_000_000 and big["n_envs"] == 32 and "task" not in big
    assert big["gamma"] == 0.99 and big["buffer_size"] == 3_000_000 and big["n_step"] == 10
    assert big["tau"] == 0.005
    assert scale.scale_overrides("three-buttons") == {"necessary_events": "all"}  # its preset
    assert scale.scale_overrides("rendezvous-25x2")["gamma"] == 0.95  # a preset
    other = scale.scale_overrides("three-buttons-30")  # no preset: scaled to the map
    assert other == {"steps": 900_000, "max_steps": 3_600, "eval_max_steps": 3_600,
                     "eps_decay": 360_000}
    assert scale.scale_overrides("rendezvous-25x4", steps=50_000)["eps_decay"] == 5_000


def test_scale_cli_tiny(tmp_path, capsys):
    sets = [f"{k}={v}" for k, v in TINY.items() if k != "steps"]
    assert cli(["scale", "--maps", "rendezvous-25x2", "--modes", "provided", "--steps",
                "400", "--jobs", "1", "--out", str(tmp_path), "--set", *sets]) == 0
    text = (tmp_path / "scale.md").read_text()
    assert "| rendezvous-25x2 | 25x25 | 2 | provided | 400 | 0/1 |" in text
    assert "(38)" in text  # the structured oracle's optimum
    assert "1 runs in" in capsys.readouterr().out


def test_scale_benchmark_rows_and_seeds(tmp_path):
    """The benchmark's rows: learnt RMs (deep) on --seeds, the others on --baseline-seeds;
    ``tabular`` is learnt RMs with the tabular learner."""
    jobs = scale.scale_jobs(["rendezvous-25x2"], ["learnt", "provided", "tabular"], [0, 1, 2],
                            baseline_seeds=[0])
    assert [(j.mode, j.agent, j.seed) for j in jobs] == [
        ("learnt", "deep", 0), ("learnt", "deep", 1), ("learnt", "deep", 2),
        ("provided", "deep", 0), ("learnt", "tabular", 0)]
    assert jobs[-1].config(tmp_path).agent == "tabular"
    tb = scale.scale_jobs(["three-buttons-50"], ["tabular"], [0], baseline_seeds=[0])
    assert tb[0].config(tmp_path).learner.n_step == 1  # the preset's 10-step is deep-only
    assert scale.MAPS[-1] == "rendezvous-50x10" and len(scale.MAPS) == 7
    sets = [f"{k}={v}" for k, v in TINY.items() if k != "steps"]
    assert cli(["scale", "--maps", "rendezvous-25x2", "--modes", "tabular", "--seeds", "1",
                "--steps", "400", "--jobs", "1", "--out", str(tmp_path), "--set", *sets]) == 0
    assert (tmp_path / "rendezvous-25x2-learnt-tabular-s0" / "summary.json").is_file()
    text = (tmp_path / "scale.md").read_text()
    assert "| rendezvous-25x2 | 25x25 | 2 | learnt (tabular) | 400 | 0/1 |" in text
    assert "other rows: seeds [0]" in text


def test_cli_help_lists_subcommands():
    proc = subprocess.run([sys.executable, "-m", "deeprm.experiments", "--help"], cwd=ROOT,
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and "paper" in proc.stdout and "scale" in proc.stdout


def test_cli_exits_2_when_every_run_failed(tmp_path, capsys):
    args = ["scale", "--maps", "rendezvous-25x2", "--modes", "provided", "global", "--steps",
            "400", "--jobs", "1", "--out", str(tmp_path), "--set", "lr=-1.0"]
    assert cli(args) == 2  # settled without a worker: --lr must be positive
    out, err = capsys.readouterr()
    assert "2 runs in" in out and "2 failed" in out
    assert "python -m deeprm.experiments: error: every run failed (2 of 2)" in err
    assert (tmp_path / "scale.md").is_file()  # the table is still written


def test_held_team_success_needs_nine_of_the_last_ten_evaluations():
    from deeprm.experiments.report import held_from

    def rows(successes):
        return [{"step": 1000 * (k + 1), "team_success": s} for k, s in enumerate(successes)]

    assert held_from(rows([0, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1])) == 2000
    assert held_from(rows([0, 1, 0, 1, 1, 1, 1, 1, 1, 1, 1, 1])) == 2000  # one miss allowed
    # two misses within ten evaluations: held only from after them
    assert held_from(rows([0, 1, 0, 0, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1])) == 5000
    assert held_from(rows([1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 0])) is None  # the last lost
    assert held_from(rows([1, 0, 1, 0, 1, 0, 1, 0, 1, 0, 1, 1])) is None
    assert held_from(rows([0, 0, 1])) is None  # a short run: one miss at most as well
    assert held_from(rows([0, 1, 1])) == 2000
