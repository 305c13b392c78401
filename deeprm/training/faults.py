"""Fault injection for the kill -9 tests: ``DEEPRM_KILL=POINT:N`` SIGKILLs the process the
N-th time it passes ``point(POINT)`` (N defaults to 1).

Points: ``relearn`` (an inducer call has answered, its RM not yet in use), ``checkpoint``
(half of ``checkpoint.pt``'s temporary file written). ``--debug-kill-at STEP`` kills at an
evaluation. Unset, :func:`point` costs one dictionary look-up.
"""

from __future__ import annotations

import os
import signal

ENV = "DEEPRM_KILL"
_passed: dict[str, int] = {}


def point(name: str) -> None:
    """SIGKILL this process if ``DEEPRM_KILL`` names ``name`` and its count is reached."""
    spec = os.environ.get(ENV)
    if not spec:
        return
    want, _, count = spec.partition(":")
    if want != name:
        return
    _passed[name] = _passed.get(name, 0) + 1
    if _passed[name] >= int(count or 1):
        os.kill(os.getpid(), signal.SIGKILL)
