"""A run's directory: config, metrics, learnt RMs, checkpoints.

:func:`prepare` checks a config and takes its directory before torch loads (bad input fails
fast); the rest writes and reads the files:

    config.json      the full Config of the run
    metrics.jsonl    one row per team evaluation (deterministic: same seed, same file)
    timing.jsonl     wall-clock per evaluation (steps/s, inducer seconds): not deterministic
    rms/agent{i}/    every RM agent i used, as rm{k}-step{step}.{txt,json,dot}
    rms/global/      --rm global: the learnt global RM
    last_eval.json   the latest evaluation's first episode (positions, RM states, labels)
    recording.rrd    the Rerun recording (deeprm/recording.py; resumed runs add
                     recording-resumed-<step>.rrd)
    checkpoint.pt    everything needed to continue (written atomically)
    summary.json     final figures, written at the end
"""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
from pathlib import Path
from typing import IO, NamedTuple

from deeprm.config import Config
from deeprm.envs.named import get_map
from deeprm.rm import RewardMachine, dumps, to_dot

CHECKPOINT = "checkpoint.pt"


class Prepared(NamedTuple):
    """A run about to start: its config, its directory, whether it resumes, and the
    directory's lock (held until the process ends, so two processes never write one run)."""

    cfg: Config
    dir: Path
    resuming: bool
    held: IO[str]


def prepare(cfg: Config) -> Prepared:
    """Check ``cfg`` (flags, map, run directory) and take the run directory: a new run's
    ``config.json`` is written, a resumed run's read back. Imports no torch, so bad input
    fails in a fraction of a second (``train.py`` calls this before loading torch)."""
    cfg.validate()
    get_map(cfg.task)  # a bad --task fails before anything is written
    if cfg.resume is not None:
        run_dir = Path(cfg.resume)
        path = run_dir / "config.json"
        if not path.exists():
            raise FileNotFoundError(f"{path}: not a run directory (no config.json)")
        held = lock(run_dir)
        saved = Config.from_json(path.read_text())
        # progress, recording and the test-only kill switch come from this command line
        resumed = dataclasses.replace(saved, progress=cfg.progress, rerun=cfg.rerun,
                                      debug_kill_at=cfg.debug_kill_at)
        return Prepared(resumed, run_dir, True, held)
    run_dir = cfg.run_dir()
    if (run_dir / "config.json").exists() and not cfg.overwrite:
        raise FileExistsError(f"{run_dir} already holds a run: pass --resume {run_dir} to "
                              f"continue it, --overwrite to replace it, or another --out")
    held = lock(run_dir)
    clear(run_dir)
    write_atomic(run_dir / "config.json", cfg.to_json())
    return Prepared(cfg, run_dir, False, held)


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


def clear(run_dir: Path) -> None:
    """Remove a run's files (for --overwrite), keeping the held ``.lock``."""
    for path in run_dir.iterdir():
        if path.name != ".lock":
            shutil.rmtree(path) if path.is_dir() else path.unlink()


def write_atomic(path: Path, data: bytes | str) -> None:
    """Write ``data`` to ``path`` via a temporary file and a rename: never half-written."""
    tmp = path.with_name(path.name + ".tmp")
    mode = "wb" if isinstance(data, bytes) else "w"
    with open(tmp, mode) as f:
        f.write(data)
    os.replace(tmp, path)


def append_jsonl(path: Path, row: dict) -> None:
    with open(path, "a") as f:
        f.write(json.dumps(row, sort_keys=True) + "\n")


def read_jsonl(path: Path) -> list[dict]:
    if not path.exists():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def truncate_jsonl(path: Path, max_step: int) -> None:
    """Keep the rows with ``step <= max_step`` (rows written after the last checkpoint)."""
    rows = [r for r in read_jsonl(path) if r["step"] <= max_step]
    write_atomic(path, "".join(json.dumps(r, sort_keys=True) + "\n" for r in rows))


def write_rm(folder: Path, stem: str, rm: RewardMachine) -> None:
    """``rm`` as text, JSON and DOT under ``folder/stem.*``."""
    folder.mkdir(parents=True, exist_ok=True)
    write_atomic(folder / f"{stem}.txt", dumps(rm, "text"))
    write_atomic(folder / f"{stem}.json", dumps(rm, "json"))
    write_atomic(folder / f"{stem}.dot", to_dot(rm, name=stem.replace("-", "_")))


def save_checkpoint(run_dir: Path, state: dict) -> None:
    import torch

    tmp = run_dir / (CHECKPOINT + ".tmp")
    torch.save(state, tmp)
    os.replace(tmp, run_dir / CHECKPOINT)


def load_checkpoint(run_dir: Path) -> dict:
    path = run_dir / CHECKPOINT
    if not path.exists():
        raise FileNotFoundError(f"{path}: no checkpoint to resume from")
    import torch

    return torch.load(path, weights_only=False)
