"""The induction benchmark's peer, dfa-identify (PyPI: SAT-based minimal DFA
identification), run from its own venv (``benchmarks/peers/venv``, created on first use)
through ``benchmarks/peer_dfa_identify.py``: it pins packages the project must not
inherit, so it is never a dependency of ``deeprm``."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

from deeprm.induction.traces import TraceSet, strip_empty

HERE = Path(__file__).resolve().parent
PEER_VENV = HERE / "peers" / "venv"
PEER_RUNNER = HERE / "peer_dfa_identify.py"
REPEAT_BELOW = 1.0  # seconds: faster cases are timed as the best of --repeat runs
TIME_FLOOR = 1e-6  # seconds: the least time a speed-up divides by (a microsecond)


def log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def secs(seconds: float) -> str:
    """Seconds with two decimals, four below 0.01 s (the direct two-state calls), and in
    scientific notation below 0.0001 s."""
    if seconds >= 0.01:
        return f"{seconds:.2f}"
    return f"{seconds:.4f}" if seconds >= 1e-4 else f"{seconds:.1e}"


def peer_python(venv: Path = PEER_VENV, package: str = "dfa-identify",
                module: str = "dfa_identify") -> tuple[Path | None, str]:
    """The python of a peer's own venv with ``package`` installed (created on first use),
    or None and why not."""
    python = venv / "bin" / "python"
    if python.exists() and _imports(python, module):
        return python, ""
    log(f"creating {venv} and installing {package} (once) ...")
    try:
        subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True,
                       capture_output=True, text=True, timeout=300)
        subprocess.run([str(python), "-m", "pip", "install", "-q", package], check=True,
                       capture_output=True, text=True, timeout=900)
    except subprocess.CalledProcessError as e:
        return None, f"pip could not install {package}: {(e.stderr or '').strip()[-300:]}"
    except (OSError, subprocess.TimeoutExpired) as e:
        return None, f"could not set up the {package} venv: {e}"
    return (python, "") if _imports(python, module) else (None, f"{module} does not import")


def _imports(python: Path, module: str) -> bool:
    probe = subprocess.run([str(python), "-c", f"import {module}"], capture_output=True)
    return probe.returncode == 0


def peer_examples(traces: TraceSet) -> dict[str, list[list[str]]]:
    """Goal traces as accepted words, incomplete as rejected; a symbol per label
    (its propositions joined by ``+``), empty labels stripped, duplicates merged."""
    def words(ts: set) -> list[list[str]]:
        stripped = {tuple("+".join(sorted(label)) for label in strip_empty(t)) for t in ts}
        return [list(w) for w in sorted(stripped, key=lambda w: (len(w), w))]

    return {"accepting": words(traces.goal), "rejecting": words(traces.incomplete)}


def run_peer(python: Path, traces: TraceSet, timeout: float, repeat: int = 1
             ) -> tuple[str, float | None]:
    """``(cell text, seconds or None)`` of dfa-identify on the examples of ``traces`` (the
    best of ``repeat`` runs if its first takes under ``REPEAT_BELOW``)."""
    data = json.dumps({**peer_examples(traces), "repeat": repeat, "repeat_below": REPEAT_BELOW,
                       "repeat_budget": timeout / 2})  # repeats never run into the timeout
    env = {**os.environ, "PYTHONHASHSEED": "0"}
    try:
        out = subprocess.run([str(python), str(PEER_RUNNER)], input=data, text=True,
                             capture_output=True, timeout=timeout, env=env)
    except subprocess.TimeoutExpired:
        return f"timeout ({timeout:.0f} s)", None
    if out.returncode != 0:
        last = (out.stderr.strip().splitlines() or ["?"])[-1]
        log(f"dfa-identify failed: {out.stderr.strip()[-500:]}")
        return f"error: {last[:40]}", None
    res = json.loads(out.stdout)
    return f"{secs(res['seconds'])} ({res['states']})", res["seconds"]


def speed_up(ours: float | None, peer: float | None, peer_timeout: float | None) -> str:
    """Peer time over ours (single runs: below a millisecond, expect noise); a lower bound
    if the peer timed out; "-" if ours timed out or no bound holds."""
    if ours is None:
        return "-"
    if peer is not None:
        ratio = peer / max(ours, TIME_FLOOR)
        return f"{ratio:.0f}x" if ratio >= 10 else f"{ratio:.1f}x"
    if peer_timeout is None or peer_timeout <= ours:
        return "-"  # no bound: the peer was stopped before ours finished
    bound = peer_timeout / max(ours, TIME_FLOOR)
    return f">{math.floor(bound)}x" if bound >= 10 else f">{math.floor(bound * 10) / 10:g}x"
