"""train.py as the tests run it: in a fresh interpreter, as a user does (the CLI proper,
kill -9, a resume after a crash), or in this one (``main(parse(argv))``, the same code from
argv on, without the ~5 s a fresh interpreter spends importing torch, TensorDict, TorchRL and
rerun before the first step)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SHORT = ["--steps", "1600", "--eval-every", "400", "--eval-episodes", "2",
         "--eval-max-steps", "40", "--learning-starts", "100", "--no-progress"]
# the flags of the run that tests share (``shared_learnt_run`` in conftest.py; its agent 1
# relearns its RM at step 408)
LEARNT_RUN = ["--task", "rendezvous", "--rm", "learnt", "--seed", "7", *SHORT,
              "--eps-start", "0.9"]


def train(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    """``python train.py ARGS`` in a fresh interpreter; with ``check``, a failure raises with
    the end of its stderr."""
    proc = subprocess.run([sys.executable, str(ROOT / "train.py"), *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=600)
    if check and proc.returncode != 0:
        raise AssertionError(f"train.py failed ({proc.returncode}):\n{proc.stderr[-3000:]}")
    return proc


def cli():
    """The ``train`` module (train.py at the repository root), imported in this process."""
    if str(ROOT) not in sys.path:
        sys.path.insert(0, str(ROOT))
    import train

    return train


def train_here(*args: str) -> int:
    """train.py's ``main(parse(ARGS))`` in this process; its exit code."""
    return cli().main(cli().parse(list(args)), cli().given_fields(list(args)))


def rows(run: Path) -> list[dict]:
    """A run directory's ``metrics.jsonl``, one dict an evaluation."""
    return [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]
