"""Run a grid of independent training jobs, locally in processes or on Ray.

Each :class:`Job` is one ``deeprm.training.run.train`` call into
``{out}/{task}-{mode}-{agent}-s{seed}`` (the naming of ``benchmarks/learning.py``, so runs are
shared). A finished run (``summary.json``) is skipped; a run with ``checkpoint.pt`` but no
summary is resumed; a directory with a config but no checkpoint (killed before its first
checkpoint) is started again. So a killed sweep continues where it was. A worker's own output
goes to ``train.log`` in its run directory; the sweep prints one line per finished run.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import time
import traceback
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from multiprocessing import get_context
from pathlib import Path

from deeprm.config import Config
from deeprm.experiments.report import cumulative_wall, read_jsonl
from deeprm.presets import task_config

BACKENDS = ("local", "ray")
RAY_HINT = "the ray backend needs Ray: pip install 'deeprm[ray]'"
# every finished run_grid call's results, in order (``python -m deeprm.experiments`` exits
# non-zero when every run of a sweep failed)
GRIDS: list[list[JobResult]] = []


@dataclass(frozen=True)
class Job:
    """One training run: a task, an RM mode, a seed and Config field overrides."""

    task: str
    mode: str
    seed: int
    agent: str = "deep"
    overrides: dict = field(default_factory=dict, hash=False)

    def run_dir(self, out: Path) -> Path:
        return Path(out) / f"{self.task}-{self.mode}-{self.agent}-s{self.seed}"

    def config(self, out: Path) -> Config:
        return task_config(self.task, rm=self.mode, agent=self.agent, seed=self.seed,
                           out=self.run_dir(out), progress=False, **self.overrides)


@dataclass
class JobResult:
    run_dir: str
    status: str  # trained | resumed | restarted | skipped | failed
    final_success: float | None = None
    wall_s: float = 0.0
    error: str | None = None
    note: str | None = None


def parse_overrides(items: Sequence[str]) -> dict:
    """``["eval_episodes=2", "double=true"]`` -> Config field overrides (checked names)."""
    fields = Config.section_of()
    out = {}
    for item in items:
        key, sep, text = item.partition("=")
        key = key.strip().replace("-", "_")
        if not sep or key not in fields:
            raise ValueError(f"--set {item!r}: expected FIELD=VALUE with a Config field")
        try:
            value = json.loads(text)
        except json.JSONDecodeError:
            value = text
        out[key] = value
    return out


def _mismatch(job: Job, run_dir: Path) -> str | None:
    """A note when an existing run was made with other settings than ``job`` asks for."""
    path = run_dir / "config.json"
    if not path.exists():
        return None
    try:
        saved = Config.from_json(path.read_text(), str(path)).flat()
    except ValueError:
        return "existing run kept (its config.json does not parse)"
    wanted = job.config(run_dir.parent).flat()
    keys = ("task", "rm", "agent", "seed", *job.overrides)
    diff = [f"{k}={saved.get(k)!r} (asked {wanted[k]!r})" for k in keys
            if k in wanted and saved.get(k) != wanted[k]]
    return "existing run kept with " + ", ".join(diff) if diff else None


def run_job(job: Job, out: str | Path) -> JobResult:
    """Train, resume or skip one job; never raises (a failure is a ``failed`` result)."""
    import torch

    torch.set_num_threads(1)
    run_dir = job.run_dir(Path(out))
    note = _mismatch(job, run_dir)
    summary = run_dir / "summary.json"
    if summary.exists():
        return JobResult(str(run_dir), "skipped", _final(run_dir), 0.0, note=note)
    if (run_dir / "checkpoint.pt").exists():
        status, cfg = "resumed", Config.make(resume=run_dir, progress=False)
    elif (run_dir / "config.json").exists():
        status, cfg = "restarted", job.config(Path(out)).replace(overwrite=True)
    else:
        # the folder holds at most this runner's train.log: --overwrite writes the run beside it
        status, cfg = "trained", job.config(Path(out)).replace(overwrite=True)
    run_dir.mkdir(parents=True, exist_ok=True)
    from deeprm.training.run import train

    t0 = time.perf_counter()
    with open(run_dir / "train.log", "a") as log, contextlib.redirect_stdout(log):
        try:
            train(cfg)
        except Exception as err:  # one bad run must not end the sweep
            traceback.print_exc(file=log)
            return JobResult(str(run_dir), "failed", None, time.perf_counter() - t0,
                             error=f"{type(err).__name__}: {err}", note=note)
    return JobResult(str(run_dir), status, _final(run_dir), time.perf_counter() - t0,
                     note=note)


def _final(run_dir: Path) -> float | None:
    path = run_dir / "summary.json"
    return json.loads(path.read_text()).get("final_team_success") if path.exists() else None


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def _init_worker() -> None:
    import torch

    torch.set_num_threads(1)


def _local(jobs: list[Job], out: Path, n_jobs: int, report: Callable[[JobResult], None],
           retries: int = 1) -> None:
    pending = list(jobs)
    for attempt in range(retries + 1):
        broken: list[Job] = []
        with ProcessPoolExecutor(max_workers=max(1, min(n_jobs, len(pending))),
                                 mp_context=get_context("spawn"),
                                 initializer=_init_worker) as pool:
            futures = {pool.submit(run_job, job, str(out)): job for job in pending}
            for fut in as_completed(futures):
                try:
                    report(fut.result())
                except BrokenProcessPool:  # a worker died (killed, out of memory)
                    broken.append(futures[fut])
        if not broken:
            return
        pending = broken
        if attempt == retries:
            for job in broken:
                report(JobResult(str(job.run_dir(out)), "failed",
                                 error="worker process died (BrokenProcessPool)"))


def _ray(jobs: list[Job], out: Path, n_jobs: int | None,
         report: Callable[[JobResult], None]) -> None:
    try:
        import ray
    except ImportError as err:
        raise RuntimeError(RAY_HINT) from err
    started = not ray.is_initialized()
    if started:
        kwargs = {} if os.environ.get("RAY_ADDRESS") or n_jobs is None else {"num_cpus": n_jobs}
        ray.init(include_dashboard=False, **kwargs)
    try:
        remote = ray.remote(num_cpus=1)(run_job)
        refs = {remote.remote(job, str(out)): job for job in jobs}
        while refs:
            (ref,), _ = ray.wait(list(refs), num_returns=1)
            job = refs.pop(ref)
            try:
                report(ray.get(ref))
            except Exception as err:  # the worker died
                report(JobResult(str(job.run_dir(out)), "failed",
                                 error=f"{type(err).__name__}: {err}"))
    finally:
        if started:
            ray.shutdown()


def run_grid(jobs: Sequence[Job], out: str | Path, backend: str = "local",
             n_jobs: int | None = None, echo: Callable[[str], None] = print) -> list[JobResult]:
    """Run ``jobs`` under ``out``; prints a line per finished run and a final count."""
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; expected one of {BACKENDS}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    jobs, results, t0 = list(jobs), [], time.perf_counter()

    def report(res: JobResult) -> None:
        results.append(res)
        ok = "-" if res.final_success is None else f"{res.final_success:.2f}"
        line = (f"[{len(results)}/{len(jobs)}] {res.run_dir}: {res.status}, team success "
                f"{ok}, {res.wall_s:.1f} s")
        extra = "; ".join(x for x in (res.error, res.note) if x)
        echo(line + (f" ({extra})" if extra else ""))

    todo = []
    for job in jobs:  # finished and impossible runs are settled here, without a worker
        run_dir = job.run_dir(out)
        try:
            job.config(out).validate()
        except (TypeError, ValueError) as err:
            report(JobResult(str(run_dir), "failed", error=f"{type(err).__name__}: {err}"))
            continue
        if (run_dir / "summary.json").exists():
            wall = cumulative_wall(read_jsonl(run_dir / "timing.jsonl"))
            report(JobResult(str(run_dir), "skipped", _final(run_dir),
                             max(wall.values(), default=0.0), note=_mismatch(job, run_dir)))
        else:
            todo.append(job)
    if todo and backend == "local":
        _local(todo, out, n_jobs or _cores(), report)
    elif todo:
        _ray(todo, out, n_jobs, report)
    counts = {s: sum(r.status == s for r in results)
              for s in ("trained", "resumed", "restarted", "skipped", "failed")}
    echo(f"{len(results)} runs in {time.perf_counter() - t0:.1f} s: "
         + ", ".join(f"{n} {s}" for s, n in counts.items() if n))
    GRIDS.append(results)
    return results


def add_common_args(ap: argparse.ArgumentParser, out: str) -> None:
    """The options every experiment shares."""
    ap.add_argument("--seeds", nargs="+", type=int, default=None)
    ap.add_argument("--jobs", type=int, default=None,
                    help="parallel runs (default: one per core; ray: its CPUs)")
    ap.add_argument("--backend", choices=BACKENDS, default="local")
    ap.add_argument("--out", type=Path, default=Path(out))
    ap.add_argument("--steps", type=int, default=None, help="override the per-task budget")
    ap.add_argument("--set", nargs="+", default=[], metavar="FIELD=VALUE",
                    help="override Config fields, e.g. --set eval_episodes=2 double=true")
