import fcntl
import os
import shutil
from pathlib import Path

import pytest
import torch

from deeprm.envs.named import get_map
from tests.train_cli import LEARNT_RUN, train

# one torch thread per pytest-xdist worker (they share the cores), else two
THREADS = 1 if int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1")) > 1 else 2


@pytest.fixture(autouse=True)
def _threads():
    torch.set_num_threads(THREADS)


@pytest.fixture(scope="session")
def three_buttons():
    return get_map("three-buttons")


@pytest.fixture(scope="session")
def rendezvous2():
    return get_map("rendezvous")


@pytest.fixture(scope="session")
def rendezvous10():
    return get_map("rendezvous-10")


@pytest.fixture(scope="session")
def shared_learnt_run(tmp_path_factory) -> Path:
    """One short learnt run (``train_cli.LEARNT_RUN``, in a fresh interpreter), made once
    per test session: under pytest-xdist the workers share their base folder's parent, and
    a file lock lets the first of them train it. Its stdout is ``learnt-run.stdout`` beside
    it."""
    base = tmp_path_factory.getbasetemp()
    root = base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base
    out = root / "learnt-run"
    with open(root / "learnt-run.lock", "w") as held:
        fcntl.flock(held, fcntl.LOCK_EX)
        if not (out / "summary.json").exists():  # none yet, or a worker's failed attempt
            shutil.rmtree(out, ignore_errors=True)
            proc = train(*LEARNT_RUN, "--out", str(out))
            (root / "learnt-run.stdout").write_text(proc.stdout)
    return out


@pytest.fixture
def learnt_run(shared_learnt_run, tmp_path) -> Path:
    """A copy of the shared run of this test's own, free to lock and write to."""
    return Path(shutil.copytree(shared_learnt_run, tmp_path / "a"))
