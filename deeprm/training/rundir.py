"""A run's directory: config, metrics, learnt RMs, checkpoints.

:func:`prepare` checks a config and takes its directory before torch loads (bad input fails
fast, before anything is written); the rest writes and reads the files:

    config.json      the full Config of the run
    metrics.jsonl    one row per team evaluation (deterministic: same seed, same file)
    timing.jsonl     wall-clock and memory per evaluation (steps/s, inducer seconds, RSS):
                     not deterministic
    rms/agent{i}/    every RM agent i used, as rm{k}-step{step}.{txt,json,dot}
    rms/global/      --rm global: the learnt global RM
    last_eval.json   the latest evaluation's first episode (positions, RM states, labels)
    recording.rrd    the Rerun recording (deeprm/recording.py; resumed runs add
                     recording-resumed-<step>.rrd)
    checkpoint.pt    everything needed to continue (deeprm/training/checkpoint.py), first
                     written at the first evaluation
    summary.json     final figures, written at the end

Every file is written whole (a temporary file renamed into place) or, for the JSONL files,
appended a line at a time and read back without a torn last line (:mod:`deeprm.jsonl`).
A folder that is not a run is never cleared: ``--overwrite`` removes only the files above.
"""

from __future__ import annotations

import contextlib
import os
import shutil
from pathlib import Path
from typing import IO, NamedTuple

from deeprm.config import Config, ConfigError
from deeprm.envs.named import get_map
from deeprm.jsonl import append_jsonl, dumps_jsonl, read_jsonl
from deeprm.rm import RewardMachine, dumps, to_dot

__all__ = ["Prepared", "prepare", "abandon", "lock", "clear", "write_atomic", "append_jsonl",
           "read_jsonl", "truncate_jsonl", "write_rm", "RESUME_FLAGS"]

# what a run writes into its directory (``clear`` removes these and nothing else)
RUN_FILES = ("config.json", "metrics.jsonl", "timing.jsonl", "rms", "last_eval.json",
             "checkpoint.pt", "summary.json", "global.json")
RUN_PATTERNS = ("recording*.rrd", "*.tmp")
# flags a resumed run takes from its command line; every other setting is config.json's
RESUME_FLAGS = frozenset({"resume", "steps", "progress", "rerun", "threads",
                          "checkpoint_minutes", "debug_kill_at"})
BYTES_PER_TRANSITION = 8 * 8  # replay: observation, next observation, action, label, flags


class Prepared(NamedTuple):
    """A run about to start: its config, its directory, whether it resumes, the directory's
    lock (held until the process ends, so two processes never write one run), and whether
    this process made the directory."""

    cfg: Config
    dir: Path
    resuming: bool
    held: IO[str]
    created: bool = False


def prepare(cfg: Config, given: frozenset[str] = frozenset()) -> Prepared:
    """Check ``cfg`` (flags, map, resources, run directory) and take the run directory: a new
    run's ``config.json`` is written, a resumed run's read back and checked. ``given``: the
    Config fields named on the command line (a resumed run accepts only
    :data:`RESUME_FLAGS`). Imports no torch, so bad input fails in a fraction of a second."""
    cfg.validate()
    gridmap = get_map(cfg.task)  # a bad --task fails before anything is written
    if cfg.run.resume is not None:
        return _prepare_resume(cfg, given)
    check_resources(cfg, gridmap.n_agents)
    run_dir = cfg.run_dir()
    if run_dir.exists() and not run_dir.is_dir():
        raise FileExistsError(f"--out {run_dir}: exists and is not a folder")
    if (run_dir / "config.json").exists() and not cfg.run.overwrite:
        raise FileExistsError(f"{run_dir} already holds a run: pass --resume {run_dir} to "
                              f"continue it, --overwrite to replace it, or another --out")
    others = sorted(p.name for p in run_dir.iterdir() if p.name != ".lock") \
        if run_dir.is_dir() else []
    if others and not cfg.run.overwrite and not (run_dir / "config.json").exists():
        raise FileExistsError(
            f"--out {run_dir}: the folder exists and is not a run directory (it holds "
            f"{len(others)} file(s), e.g. {others[0]!r}); pass another --out, or --overwrite "
            "to write the run into it (only a run's own files are replaced)")
    created = not run_dir.exists()
    held = lock(run_dir)
    clear(run_dir)
    write_atomic(run_dir / "config.json", cfg.to_json())
    return Prepared(cfg, run_dir, False, held, created)


def _prepare_resume(cfg: Config, given: frozenset[str]) -> Prepared:
    run_dir = Path(cfg.run.resume)
    path = run_dir / "config.json"
    if not path.exists():
        raise FileNotFoundError(f"{path}: not a run directory (no config.json)")
    fixed = sorted(given - RESUME_FLAGS)
    if fixed:
        flags = ", ".join("--" + f.replace("_", "-") for f in fixed)
        allowed = ", ".join("--" + f.replace("_", "-") for f in sorted(RESUME_FLAGS))
        raise ConfigError(f"--resume {run_dir}: {flags} cannot change a run in progress (its "
                          f"settings are {path}'s); a resumed run takes only {allowed}")
    held = lock(run_dir)
    try:
        saved = Config.load(path)
        # progress, recording and the test-only kill switch always come from this command
        # line; steps, threads and checkpoint_minutes where it names them
        mine = cfg.flat()
        taken = {"progress", "rerun", "debug_kill_at", "resume"} | (given & RESUME_FLAGS)
        resumed = saved.replace(**{f: mine[f] for f in taken})
        try:
            resumed.validate()
        except ValueError as e:
            raise ConfigError(f"{path}: {e}") from None
        check_resources(resumed, get_map(resumed.task).n_agents)
        if resumed.run.steps != saved.run.steps:  # --steps extends (or shortens) the run for good
            write_atomic(path, resumed.replace(resume=saved.run.resume).to_json())
    except BaseException:
        held.close()
        raise
    return Prepared(resumed, run_dir, True, held)


def check_resources(cfg: Config, n_agents: int) -> None:
    """ConfigError if ``cfg`` asks for more than this machine has: threads beyond its cores,
    or a replay larger than its memory (the replay is allocated whole on the first step)."""
    cores = os.cpu_count() or 1
    if cfg.run.threads > cores:
        raise ConfigError(f"--threads {cfg.run.threads}: this machine has {cores} core(s)")
    if cfg.agent == "deep":
        need = cfg.learner.buffer_size * n_agents * (BYTES_PER_TRANSITION + 8 * cfg.learner.n_step)
        have = _memory_bytes()
        if have is not None and need > have:
            raise ConfigError(
                f"--buffer-size {cfg.learner.buffer_size}: {n_agents} agents' replays need about "
                f"{need / 2**30:.1f} GiB, this machine has {have / 2**30:.1f} GiB")


def _memory_bytes() -> int | None:
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        return None


def lock(run_dir: Path) -> IO[str]:
    """Hold ``run_dir/.lock`` exclusively while this process writes the run (the OS drops it
    when the process ends, kill -9 included); FileExistsError if another process holds it."""
    import fcntl

    run_dir.mkdir(parents=True, exist_ok=True)
    handle = open(run_dir / ".lock", "a")  # noqa: SIM115 - held for the whole run
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        handle.close()
        raise FileExistsError(f"{run_dir} is being written by another process") from None
    return handle


def run_files(run_dir: Path) -> list[Path]:
    """The files and folders of ``run_dir`` that a run writes (:data:`RUN_FILES`)."""
    found = [run_dir / name for name in RUN_FILES if (run_dir / name).exists()]
    for pattern in RUN_PATTERNS:
        found += sorted(run_dir.glob(pattern))
    return found


def clear(run_dir: Path, keep: tuple[str, ...] = ()) -> None:
    """Remove a run's own files (for --overwrite, or a restart), nothing else of the folder."""
    for path in run_files(run_dir):
        if path.name not in keep:
            shutil.rmtree(path) if path.is_dir() else path.unlink()


def abandon(prepared: Prepared) -> None:
    """Undo :func:`prepare` for a new run that failed before its first checkpoint: its files
    go, and its folder too if this process made it and nothing else is in it."""
    clear(prepared.dir)
    if prepared.created:
        (prepared.dir / ".lock").unlink(missing_ok=True)
        with contextlib.suppress(OSError):  # something else is in it: it stays
            prepared.dir.rmdir()


def write_atomic(path: Path, data: bytes | str) -> None:
    """Write ``data`` to ``path`` via a temporary file and a rename: never half-written."""
    tmp = path.with_name(path.name + ".tmp")
    mode = "wb" if isinstance(data, bytes) else "w"
    with open(tmp, mode) as f:
        f.write(data)
    os.replace(tmp, path)


def truncate_jsonl(path: Path, max_step: int) -> None:
    """Keep the rows with ``step <= max_step`` (rows written after the last checkpoint)."""
    if path.exists():
        write_atomic(path, dumps_jsonl([r for r in read_jsonl(path)
                                        if r.get("step", 0) <= max_step]))


def write_rm(folder: Path, stem: str, rm: RewardMachine) -> None:
    """``rm`` as text, JSON and DOT under ``folder/stem.*``."""
    folder.mkdir(parents=True, exist_ok=True)
    write_atomic(folder / f"{stem}.txt", dumps(rm, "text"))
    write_atomic(folder / f"{stem}.json", dumps(rm, "json"))
    write_atomic(folder / f"{stem}.dot", to_dot(rm, name=stem.replace("-", "_")))
