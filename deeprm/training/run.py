"""The training run: Algorithm 1 for every agent, team evaluations, files, checkpoints.

``train(cfg)`` is what ``train.py`` calls. One iteration steps every agent's batch of
isolated envs once (``n_envs`` transitions per agent, :class:`~deeprm.training.team.Team`).
Every ``eval_every`` transitions the team is evaluated acting together, a metrics row is
written, new RMs are saved, and (every ``checkpoint_minutes``) a checkpoint is taken;
``--resume DIR`` continues from it.
"""

from __future__ import annotations

import json
import math
import os
import random
import sys
import time
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from deeprm.config import Config
from deeprm.envs.named import get_map
from deeprm.recording import Recorder
from deeprm.rm.io_json import to_dict
from deeprm.scene import metric_values
from deeprm.training import checkpoint, rundir
from deeprm.training.evaluate import EvalResult, evaluate_team
from deeprm.training.initial import initial_rms
from deeprm.training.team import Team


class Run:
    def __init__(self, cfg: Config, run_dir: Path) -> None:
        self.cfg, self.dir = cfg, run_dir
        self.device = torch.device(cfg.run.device)
        self.map = get_map(cfg.task)
        init = initial_rms(cfg, self.map)
        self.notes, self.global_info = init.notes, init.info
        if init.global_rm is not None:
            rundir.write_rm(run_dir / "rms" / "global", "global", init.global_rm)
        self.team = Team(cfg, self.map, list(init.rms), learn=init.learn, device=self.device,
                         seed=cfg.run.seed * 1000)
        self.agents = self.team.agents
        self.evals, self.written = 0, [0] * len(self.agents)
        self.losses: list[float] = []
        self.last: EvalResult | None = None
        self.recorder = Recorder(run_dir, "off")  # train() sets the run's

    @property
    def step(self) -> int:
        return self.team.steps

    def iterate(self) -> None:
        loss = self.team.step()
        if loss is not None:
            self.losses.append(loss)

    def evaluate(self) -> dict:
        cfg = self.cfg
        self.last = res = evaluate_team(
            self.map, self.team.learner, self.team.tracker.trms,
            episodes=cfg.evaluation.eval_episodes, max_steps=cfg.evaluation.eval_max_steps,
            seed=cfg.run.seed * 7_777 + self.evals, labelling=cfg.env.labelling, slip=cfg.env.slip,
            device=self.device, record=True)
        self.evals += 1
        deep = cfg.agent == "deep"
        row = {"step": self.step, "team_success": res.team_success,
               "team_steps": res.team_steps,
               "rm_states": [a.rm.n_states for a in self.agents],
               "loss": float(np.mean(self.losses)) if self.losses else None,
               "epsilon": [round(a.epsilon(self.step), 4) for a in self.agents]
               if deep else None,
               "replay": [len(self.team.learner.replay)] * len(self.agents) if deep else None,
               "episodes": [a.stats.episodes for a in self.agents],
               "goal_episodes": [a.stats.goal_episodes for a in self.agents],
               "inducer_calls": [a.stats.inducer_calls for a in self.agents],
               "examples": [len(a.examples) for a in self.agents]}
        self.losses = []
        self.save_rms()
        self.save_episode(res)
        return row

    def save_episode(self, res: EvalResult) -> None:
        """``last_eval.json``: the first episode of this evaluation, for playback."""
        episode = {"step": self.step, "task": self.cfg.task, "success": res.successes[0],
                   "steps": res.steps[0], "positions": res.positions,
                   "rm_states": res.rm_states, "flags": res.flags,
                   "flag_names": list(res.flag_names), "labels": res.labels,
                   "rms": [to_dict(a.rm) for a in self.agents]}
        rundir.write_atomic(self.dir / "last_eval.json", json.dumps(episode))
        self.recorder.log_episode(self.step, self.map, episode)

    def save_rms(self) -> None:
        for i, a in enumerate(self.agents):
            for k in range(self.written[i], len(a.stats.history)):
                ev = a.stats.history[k]
                rundir.write_rm(self.dir / "rms" / f"agent{i + 1}", f"rm{k}-step{ev.step}",
                                ev.rm)
                self.recorder.log_rm(i, ev.rm, ev.step)
            self.written[i] = len(a.stats.history)

    def state_dict(self) -> dict:
        return {"team": self.team.state_dict(), "evals": self.evals,
                "written": self.written, "losses": self.losses,
                "torch_rng": torch.get_rng_state(), "python_rng": random.getstate(),
                "numpy_rng": np.random.get_state(), "step": self.step}

    def load_state_dict(self, state: dict) -> None:
        self.team.load_state_dict(state["team"])
        self.evals, self.written, self.losses = state["evals"], state["written"], state["losses"]
        torch.set_rng_state(state["torch_rng"])
        random.setstate(state["python_rng"])
        np.random.set_state(state["numpy_rng"])


def train(cfg: Config, prepared: rundir.Prepared | None = None) -> Path:
    """Run (or resume) the training described by ``cfg``; returns the run directory.
    ``prepared``: :func:`rundir.prepare`'s answer for ``cfg``, when the caller took it."""
    prepared = prepared or rundir.prepare(cfg)
    cfg, run_dir, resuming = prepared.cfg, prepared.dir, prepared.resuming
    torch.set_num_threads(cfg.run.threads)
    torch.manual_seed(cfg.run.seed)
    random.seed(cfg.run.seed)
    np.random.seed(cfg.run.seed)
    if resuming and not checkpoint.exists(run_dir):
        # killed before its first checkpoint: the same run from the start gives the same files
        print(f"{run_dir} has no checkpoint yet: starting it again from step 0")
        rundir.clear(run_dir, keep=("config.json",))
        resuming = False
    state = checkpoint.load(run_dir) if resuming else None
    run = Run(cfg, run_dir)
    metrics, timing = run_dir / "metrics.jsonl", run_dir / "timing.jsonl"
    if state is not None:
        state, saved = state
        changed = _changed(cfg, Config.from_json(saved, f"{run_dir / checkpoint.NAME}"))
        if changed:
            raise checkpoint.CheckpointError(
                f"{run_dir / 'config.json'} no longer matches the run's checkpoint "
                f"({', '.join(changed)}); restore it, or start again with --overwrite")
        if state["step"] > cfg.run.steps:
            raise ValueError(f"--steps {cfg.run.steps}: {run_dir} is already at step "
                             f"{state['step']}")
        run.load_state_dict(state)
        rundir.truncate_jsonl(metrics, state["step"])
        rundir.truncate_jsonl(timing, state["step"])
        print(f"resuming {run_dir} at step {state['step']}")
    # a resumed run records to a new file, starting with the RMs in force at the checkpoint
    run.recorder = rec = Recorder(run_dir, cfg.run.rerun, name=f"recording-resumed-{run.step}.rrd"
                                  if resuming else "recording.rrd")
    for i, a in enumerate(run.agents if resuming else []):
        if run.written[i]:
            ev = a.stats.history[run.written[i] - 1]
            rec.log_rm(i, ev.rm, ev.step)
    for note in run.notes:
        print(note)
    if run.global_info:
        rundir.write_atomic(run_dir / "global.json", json.dumps(run.global_info, indent=2))
    t0, last_ckpt = time.perf_counter(), -math.inf  # the first evaluation checkpoints
    start = run.step
    bar = tqdm(total=cfg.run.steps, initial=start, unit="step", disable=not cfg.run.progress,
               file=sys.stdout, dynamic_ncols=True, mininterval=1.0)
    next_eval = (run.step // cfg.evaluation.eval_every + 1) * cfg.evaluation.eval_every
    while run.step < cfg.run.steps:
        before = run.step
        run.iterate()
        bar.update(run.step - before)
        if run.step >= next_eval or run.step >= cfg.run.steps:
            next_eval += cfg.evaluation.eval_every
            row = run.evaluate()
            rundir.append_jsonl(metrics, row)
            rec.log_scalars(row["step"], metric_values(row))
            wall = time.perf_counter() - t0
            rundir.append_jsonl(timing, {
                "step": run.step, "wall_s": round(wall, 3),
                "steps_per_s": round((run.step - start) / max(wall, 1e-9), 1),
                "inducer_seconds": [round(a.stats.inducer_seconds, 3) for a in run.agents],
                "rss_mb": _rss_mb()})
            bar.set_postfix(success=f"{row['team_success']:.2f}",
                            steps=f"{row['team_steps']:.0f}",
                            rm="/".join(str(n) for n in row["rm_states"]), refresh=False)
            if time.perf_counter() - last_ckpt >= 60 * cfg.run.checkpoint_minutes:
                checkpoint.save(run_dir, run.state_dict(), cfg.to_json())
                last_ckpt = time.perf_counter()
            if cfg.run.debug_kill_at and run.step >= cfg.run.debug_kill_at:
                import signal
                os.kill(os.getpid(), signal.SIGKILL)  # tests: a crash between checkpoints
    bar.close()
    checkpoint.save(run_dir, run.state_dict(), cfg.to_json())
    rec.close()
    _summary(run, run_dir, time.perf_counter() - t0)
    return run_dir


def _changed(cfg: Config, saved: Config) -> list[str]:
    """The settings (other than those a resume may set) in which ``cfg`` and ``saved``
    differ."""
    mine, theirs = cfg.flat(), saved.flat()
    return [f"{k}: {theirs[k]!r} there, {mine[k]!r} here" for k in mine
            if k not in rundir.RESUME_FLAGS and k != "out" and mine[k] != theirs[k]]


def _rss_mb() -> float | None:
    """This process's resident memory in MiB (Linux: /proc/self/statm), else None."""
    try:
        pages = int(Path("/proc/self/statm").read_text().split()[1])
    except (OSError, ValueError, IndexError):
        return None
    return round(pages * os.sysconf("SC_PAGE_SIZE") / 2**20, 1)


def _summary(run: Run, run_dir: Path, wall: float) -> None:
    rows = rundir.read_jsonl(run_dir / "metrics.jsonl")
    first = next((r["step"] for r in rows if r["team_success"] >= 1.0), None)
    last = rows[-1] if rows else {}
    summary = {"steps": run.step, "first_team_success_step": first,
               "final_team_success": last.get("team_success"),
               "final_team_steps": last.get("team_steps"),
               "rm_states": [a.rm.n_states for a in run.agents],
               "inducer_calls": [a.stats.inducer_calls for a in run.agents],
               "inducer_seconds": [round(a.stats.inducer_seconds, 3) for a in run.agents],
               "wall_s_this_session": round(wall, 1), "notes": run.notes}
    rundir.write_atomic(run_dir / "summary.json", json.dumps(summary, indent=2))
    success, steps = summary["final_team_success"], summary["final_team_steps"]
    print(f"done: {run.step} steps/agent, team success "
          f"{'-' if success is None else f'{success:.2f}'}, steps to goal "
          f"{'-' if steps is None else f'{steps:.1f}'}, RM states {summary['rm_states']}, "
          f"first success at step {first}; files in {run_dir}/")
