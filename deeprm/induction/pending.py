"""A question being answered in a subprocess of this interpreter: LearnRM's handle on
CaDiCaL (``induction.sat``), which python-sat cannot interrupt, so a deadline kills the
process instead. The child reads the problem as JSON on stdin and writes its answers,
and its progress reports (lines that begin ``{"progress"``), one JSON line each.

The child dies with its parent (:func:`die_with_parent`, called first thing by the child's
entry point): a parent killed with SIGKILL cannot close it, and a child left behind would
spin on at full CPU until its next write to the dead parent's pipe."""

from __future__ import annotations

import ctypes
import json
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

POLL = 0.02  # seconds between checks of the subprocess, the deadline and ``stop``
PROGRESS = '{"progress"'  # how the child's progress lines begin (json.dumps' spacing)
PARENT_ENV = "DEEPRM_SOLVER_PARENT"  # the pid of the process a solver child must die with
WATCH = 0.25  # seconds between the child's checks that its parent still lives
_PR_SET_PDEATHSIG = 1  # prctl(2)


def die_with_parent() -> None:
    """End this process (a solver child) when its parent ends, however that ends: on Linux
    the kernel sends it SIGKILL (``prctl(PR_SET_PDEATHSIG)``); a parent that died before
    that was set is caught at once by its pid (:data:`PARENT_ENV`, else the parent at the
    call); and a watchdog thread checks ``os.getppid()`` every :data:`WATCH` seconds (the
    only guard elsewhere; it cannot run while CaDiCaL holds the GIL, the kernel's signal
    can). The parent-death signal comes when the parent *thread* that started the child
    ends: a :class:`Pending` must not outlive the thread that made it (LearnRM closes its
    own before its call returns)."""
    given = os.environ.get(PARENT_ENV, "")
    parent = int(given) if given.isdigit() else os.getppid()
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, ctypes.c_ulong(signal.SIGKILL), ctypes.c_ulong(0),
                       ctypes.c_ulong(0), ctypes.c_ulong(0))
        except (OSError, AttributeError):  # no libc to call: the watchdog alone
            pass
    if os.getppid() != parent:  # orphaned already (reparented to init or a subreaper)
        os._exit(1)
    threading.Thread(target=_watch, args=(parent,), daemon=True, name="die-with-parent").start()


def _watch(parent: int) -> None:
    while True:
        time.sleep(WATCH)
        if os.getppid() != parent:
            os._exit(1)


class Pending:
    """A problem being decided by ``induction.sat.decide`` in a subprocess of this
    interpreter (``induction.sat.start``); :meth:`result` waits for the answer,
    :meth:`close` kills the subprocess if it still runs. The child writes one JSON line
    per answer, provisional ones (a model whose edges it is still reducing) before the
    last, and a thread here keeps the latest, so that a deadline during the edge search
    still gets the model."""

    def __init__(self, problem: dict, command: list[str] | None = None) -> None:
        # the child imports this very package, wherever the parent found it
        root = str(Path(__file__).resolve().parents[2])
        env = {**os.environ, "PYTHONPATH": os.pathsep.join(
            [root] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]),
            PARENT_ENV: str(os.getpid())}
        command = command or [sys.executable, "-m", "deeprm.induction.sat"]  # (tests: any)
        self.proc = subprocess.Popen(command,
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, text=True, env=env)
        self.latest: str | None = None  # the child's last complete answer line
        self.progress: dict = {}  # its progress reports so far (induction.cubes), merged
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()
        try:
            self.proc.stdin.write(json.dumps(problem))
            self.proc.stdin.close()
        except BrokenPipeError:  # the child died at once: result() reports why
            pass

    def _read(self) -> None:
        for line in self.proc.stdout:
            if line.startswith(PROGRESS) and line.endswith("\n"):
                self.progress = {**self.progress, **json.loads(line)["progress"]}
            elif line.endswith("\n"):
                self.latest = line

    def done(self) -> bool:
        """Whether the subprocess has ended (its core is free)."""
        return self.proc.poll() is not None

    def result(self, deadline: float | None = None,
               stop: Callable[[], bool] | None = None) -> dict | None:
        """The answer; if ``deadline`` (a ``time.perf_counter()`` value) or ``stop()``
        comes first, the provisional answer so far (``"optimal": False``), or None if
        there is none (the subprocess then runs on until :meth:`close`)."""
        proc = self.proc
        while proc.poll() is None:
            if (deadline is not None and time.perf_counter() >= deadline) or (
                    stop is not None and stop()):
                latest = self.latest
                return None if latest is None else json.loads(latest)
            time.sleep(POLL)
        self._reader.join()
        err = proc.stderr.read()
        if proc.returncode != 0 or self.latest is None:
            last = (err.strip().splitlines() or ["no output"])[-1]
            raise RuntimeError(f"the SAT subprocess (python -m deeprm.induction.sat) failed "
                               f"with exit code {proc.returncode}: {last}")
        return json.loads(self.latest)

    def close(self) -> None:
        """Kill the subprocess if it still runs (idempotent)."""
        proc = self.proc
        if proc.poll() is None:
            proc.kill()
        proc.wait()
        self._reader.join()
        for stream in (proc.stdin, proc.stdout, proc.stderr):
            stream.close()
