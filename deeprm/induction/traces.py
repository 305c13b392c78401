"""Example traces for RM learning: goal and incomplete trace sets (paper Sec. 3.2).

A trace is a sequence of labels, a label a set of propositions. A :class:`TraceSet` keeps
the goal traces (the agent completed its sub-task: they must end in uA) and the incomplete
traces (strict prefixes of goal traces, counterexamples, timeouts: they must not reach uA),
each de-duplicated: the same trace twice adds nothing.

``add_goal(trace)`` also adds every strict prefix as incomplete (paper, Example 2).

File format (JSON Lines, one trace a line)::

    {"outcome": "goal", "labels": [[], ["by"], ["br"], ["g"]]}
    {"outcome": "incomplete", "labels": [["by"]]}
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from deeprm.rm import RewardMachine

Label = frozenset[str]
Trace = tuple[Label, ...]
OUTCOMES = ("goal", "incomplete")


class TraceError(ValueError):
    """A malformed trace or trace file (the message names file, line and reason)."""


def as_trace(labels: Iterable[Iterable[str]]) -> Trace:
    """A trace from any iterable of labels (each an iterable of proposition names)."""
    out = []
    for label in labels:
        if isinstance(label, str):
            raise TraceError(f"a label must be a set of propositions, not the string {label!r}")
        out.append(frozenset(label))
    return tuple(out)


def strip_empty(trace: Trace) -> Trace:
    """The trace without its empty labels. Every RM edge needs a positive literal, so an
    empty label never moves an RM and dropping it changes no traversal's final state."""
    return tuple(label for label in trace if label)


@dataclass
class TraceSet:
    """Goal and incomplete example traces of one agent (or of the team, for a global RM).

    ``propositions``: if given, the fixed proposition set; a trace using any other
    proposition is rejected. Otherwise the set grows with the traces (:attr:`observed`).
    """

    propositions: tuple[str, ...] | None = None
    goal: set[Trace] = field(default_factory=set)
    incomplete: set[Trace] = field(default_factory=set)

    def _check(self, trace: Trace) -> Trace:
        if self.propositions is not None:
            known = set(self.propositions)
            for t, label in enumerate(trace):
                bad = sorted(label - known)
                if bad:
                    raise TraceError(
                        f"label {t} of the trace has unknown proposition(s) {', '.join(bad)} "
                        f"(propositions: {' '.join(self.propositions)})"
                    )
        return trace

    def add_goal(self, labels: Iterable[Iterable[str]]) -> bool:
        """Add a goal trace and all its strict prefixes (as incomplete). True if new."""
        trace = self._check(as_trace(labels))
        if trace in self.goal:
            return False
        self.goal.add(trace)
        self.incomplete.update(trace[:k] for k in range(len(trace)))
        return True

    def add_incomplete(self, labels: Iterable[Iterable[str]]) -> bool:
        """Add an incomplete trace (a counterexample or a timeout). True if new."""
        trace = self._check(as_trace(labels))
        if trace in self.incomplete:
            return False
        self.incomplete.add(trace)
        return True

    def add(self, outcome: str, labels: Iterable[Iterable[str]]) -> bool:
        if outcome == "goal":
            return self.add_goal(labels)
        if outcome == "incomplete":
            return self.add_incomplete(labels)
        raise TraceError(f"outcome must be 'goal' or 'incomplete', got {outcome!r}")

    @property
    def observed(self) -> tuple[str, ...]:
        """Every proposition seen in a trace, sorted (or the fixed set if given)."""
        if self.propositions is not None:
            return self.propositions
        seen = {p for t in self.goal | self.incomplete for label in t for p in label}
        return tuple(sorted(seen))

    def __len__(self) -> int:
        return len(self.goal) + len(self.incomplete)

    def __iter__(self) -> Iterator[tuple[str, Trace]]:
        """``(outcome, trace)`` pairs in a deterministic order (goal traces first)."""
        for t in sorted(self.goal, key=_order):
            yield "goal", t
        for t in sorted(self.incomplete, key=_order):
            yield "incomplete", t

    # -- files ------------------------------------------------------------------------------
    def dumps(self, only: Sequence[str] = OUTCOMES) -> str:
        lines = [json.dumps({"outcome": o, "labels": [sorted(lab) for lab in t]})
                 for o, t in self if o in only]
        return "".join(line + "\n" for line in lines)

    def save(self, path: str | Path) -> None:
        """Write JSON Lines atomically (a temp file renamed into place)."""
        path = Path(path)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as f:
                f.write(self.dumps())
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise

    @classmethod
    def loads(cls, text: str, source: str = "<traces>",
              propositions: Sequence[str] | None = None) -> TraceSet:
        ts = cls(tuple(propositions) if propositions is not None else None)
        for lineno, raw in enumerate(text.splitlines(), start=1):
            if not raw.strip():
                continue
            where = f"{source}:{lineno}"
            try:
                obj = json.loads(raw)
            except json.JSONDecodeError as e:
                raise TraceError(f"{where}: not valid JSON: {e.msg} (column {e.colno})") from e
            if not isinstance(obj, dict) or set(obj) - {"outcome", "labels"}:
                raise TraceError(f'{where}: expected {{"outcome": ..., "labels": [...]}}, '
                                 f"got {raw.strip()[:60]}")
            if obj.get("outcome") not in OUTCOMES:
                raise TraceError(f"{where}: outcome must be 'goal' or 'incomplete', "
                                 f"got {obj.get('outcome')!r}")
            labels = obj.get("labels")
            if not isinstance(labels, list) or not all(
                isinstance(lab, list) and all(isinstance(p, str) and p for p in lab)
                for lab in labels
            ):
                raise TraceError(f"{where}: labels must be a list of lists of proposition "
                                 "names, e.g. [[], [\"by\"]]")
            try:
                ts.add(obj["outcome"], labels)
            except TraceError as e:
                raise TraceError(f"{where}: {e}") from None
        return ts

    @classmethod
    def load(cls, path: str | Path, propositions: Sequence[str] | None = None) -> TraceSet:
        try:
            text = Path(path).read_text(encoding="utf-8")
        except OSError as e:
            raise TraceError(f"{path}: cannot read trace file: {e.strerror}") from e
        return cls.loads(text, str(path), propositions)


def misfits(rm: RewardMachine, traces: TraceSet) -> tuple[list[Trace], list[Trace]]:
    """The goal traces whose traversal by ``rm`` does not end in uA, and the incomplete
    traces whose traversal does; ``rm`` fits the examples when both lists are empty.

    Traces are taken shortest first, each continuing from its longest prefix seen already:
    on a prefix-closed set this is one ``delta_u`` per trace, not one per trace and step
    (``all(rm.accepts(t) ...)`` over ThreeButtons' 70,000 incomplete prefixes: seconds).
    """
    end: dict[Trace, str] = {}  # the last state of every trace done

    def last_state(trace: Trace) -> str:
        for k in range(len(trace) - 1, 0, -1):
            u = end.get(trace[:k])
            if u is not None:
                break
        else:
            k, u = 0, rm.u0
        for label in trace[k:]:
            u = rm.delta_u(u, label)
        return u

    wrong: tuple[list[Trace], list[Trace]] = ([], [])
    kinds = (traces.goal, traces.incomplete)
    for k, t in sorted(((k, t) for k, kind in enumerate(kinds) for t in kind),
                       key=lambda x: len(x[1])):
        end[t] = last_state(t)
        if (end[t] == rm.uA) != (k == 0):
            wrong[k].append(t)
    return sorted(wrong[0], key=_order), sorted(wrong[1], key=_order)


def _order(trace: Trace) -> tuple:
    return (len(trace), [sorted(label) for label in trace])
