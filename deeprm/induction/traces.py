"""Example traces for RM learning: goal and incomplete trace sets (paper Sec. 3.2).

A trace is a sequence of labels, a label a set of propositions. A :class:`TraceSet` keeps
the goal traces (the agent completed its sub-task: they must end in uA) and the incomplete
traces (strict prefixes of goal traces, counterexamples, timeouts: they must not reach uA),
each de-duplicated: the same trace twice adds nothing.

``add_goal(trace)`` also adds every strict prefix as incomplete (paper, Example 2). The
incomplete traces are kept in a prefix trie (:class:`TraceTrie`, a set of traces): a goal
trace of n labels costs O(n) memory, not the O(n**2) of n prefix tuples.

File format (JSON Lines, one trace a line)::

    {"outcome": "goal", "labels": [[], ["by"], ["br"], ["g"]]}
    {"outcome": "incomplete", "labels": [["by"]]}
"""

from __future__ import annotations

import json
import os
import reprlib
import tempfile
from collections.abc import Iterable, Iterator, MutableSet, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from deeprm.rm.errors import read_text, text_lines, undecodable
from deeprm.rm.names import NAME_RE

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


class _Node:
    """A node of a :class:`TraceTrie`: the trace spelt by the labels from the root."""

    __slots__ = ("children", "member")

    def __init__(self) -> None:
        self.children: dict[Label, _Node] | None = None
        self.member = False  # whether the trace that ends here is in the set


class TraceTrie(MutableSet):
    """A set of traces (tuples of labels) stored as a prefix trie: a trace and all its
    prefixes cost one node per label, where a set of tuples holds every prefix whole.

    It is a :class:`~collections.abc.MutableSet`: ``in``, ``len``, iteration (in no
    particular order; :meth:`ordered` sorts), ``add``, ``discard``, ``update``, comparisons
    with other sets, and ``|``, ``&``, ``-``, ``^`` (which give a plain :class:`set`).
    Every node is in the set or an ancestor of one that is (:meth:`discard` prunes)."""

    def __init__(self, traces: Iterable[Trace] = ()) -> None:
        self._root = _Node()
        self._len = 0
        for trace in traces:
            self.add(trace)

    @classmethod
    def _from_iterable(cls, it: Iterable[Trace]) -> set[Trace]:
        return set(it)  # what the set operators give: a plain set

    def _node(self, trace: Iterable[Label]) -> _Node | None:
        node = self._root
        for label in trace:
            children = node.children
            if children is None:
                return None
            node = children.get(label)
            if node is None:
                return None
        return node

    def __contains__(self, trace: object) -> bool:
        if not isinstance(trace, tuple):
            return False
        node = self._node(trace)
        return node is not None and node.member

    def __len__(self) -> int:
        return self._len

    def __iter__(self) -> Iterator[Trace]:
        path: list[Label] = []
        stack: list[tuple[int, Label | None, _Node]] = [(0, None, self._root)]
        while stack:
            depth, label, node = stack.pop()
            del path[depth:]
            if label is not None:
                path.append(label)
            if node.member:
                yield tuple(path)
            if node.children:
                stack.extend((depth + (label is not None), lab, child)
                             for lab, child in node.children.items())

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, TraceTrie):
            return super().__eq__(other)
        # every node leads to a trace of the set, so equal sets have equal tries: compared
        # node by node, not trace by trace (a trace of n labels has n prefixes)
        if self._len != other._len:
            return False
        stack = [(self._root, other._root)]
        while stack:
            a, b = stack.pop()
            if a.member != b.member or (a.children or {}).keys() != (b.children or {}).keys():
                return False
            if a.children:
                stack.extend((child, b.children[label])  # type: ignore[index]
                             for label, child in a.children.items())
        return True

    __hash__ = None  # type: ignore[assignment]  # a mutable set

    def ordered(self) -> Iterator[Trace]:
        """The traces in :func:`_order`: shortest first, each length in the lexicographic
        order of its labels' sorted propositions (``sorted(self, key=_order)``, without
        holding every trace at once): breadth first, children in that order."""
        keys: dict[Label, list] = {}

        def key(item: tuple[Label, _Node]) -> list:
            label = item[0]
            k = keys.get(label)
            if k is None:
                k = keys[label] = sorted(label)
            return k

        # a level: (node, link), link = (label, parent's link) up to the root's None
        level: list[tuple[_Node, tuple | None]] = [(self._root, None)]
        while level:
            nxt: list[tuple[_Node, tuple | None]] = []
            for node, link in level:
                if node.member:
                    labels, up = [], link
                    while up is not None:
                        labels.append(up[0])
                        up = up[1]
                    yield tuple(reversed(labels))
                children = node.children
                if children:
                    down = children.items()
                    if len(children) > 1:
                        down = sorted(down, key=key)
                    nxt.extend((child, (label, link)) for label, child in down)
            level = nxt

    @staticmethod
    def _child(node: _Node, label: Label) -> _Node:
        """``node``'s child on ``label``, made if new."""
        if node.children is None:
            node.children = {}
        child = node.children.get(label)
        if child is None:
            child = node.children[label] = _Node()
        return child

    def add(self, trace: Trace) -> None:
        node = self._root
        for label in trace:
            node = self._child(node, label)
        if not node.member:
            node.member = True
            self._len += 1

    def add_prefixes(self, trace: Trace) -> int:
        """Add every strict prefix of ``trace`` (the empty trace included, ``trace`` itself
        not) in O(len(trace)); returns how many were new."""
        node, new, last = self._root, 0, len(trace) - 1
        for t, label in enumerate(trace):
            if not node.member:
                node.member = True
                new += 1
            if t == last:
                break
            node = self._child(node, label)
        self._len += new
        return new

    def update(self, *others: Iterable[Trace]) -> None:
        """Add every trace of ``others`` (as :meth:`set.update`)."""
        for traces in others:
            for trace in traces:
                self.add(trace)

    def discard(self, trace: Trace) -> None:
        if not isinstance(trace, tuple):
            return
        node = self._node(trace)
        if node is None or not node.member:
            return
        node.member = False
        self._len -= 1
        if node.children is None:
            self._prune(trace)

    def _prune(self, trace: Trace) -> None:
        """Remove the nodes at the end of ``trace``'s path that are neither in the set nor
        above a node that is."""
        path = [self._root]
        for label in trace:
            path.append(path[-1].children[label])  # type: ignore[index]
        for depth in range(len(trace), 0, -1):
            node, parent = path[depth], path[depth - 1]
            if node.member or node.children:
                return
            del parent.children[trace[depth - 1]]  # type: ignore[union-attr]
            if not parent.children:
                parent.children = None

    def clear(self) -> None:
        self._root, self._len = _Node(), 0

    def copy(self) -> TraceTrie:
        """A copy, node by node (no trace is made whole)."""
        out = TraceTrie()
        out._len = self._len
        stack = [(self._root, out._root)]
        while stack:
            src, dst = stack.pop()
            dst.member = src.member
            if src.children:
                dst.children = {}
                for label, child in src.children.items():
                    twin = dst.children[label] = _Node()
                    stack.append((child, twin))
        return out

    def __reduce__(self) -> tuple:
        # flat, parents first: pickling the nodes themselves recurses once per label
        labels: list[Label] = []
        parents: list[int] = []
        members: list[bool] = [self._root.member]
        stack = [(0, self._root)]
        while stack:
            index, node = stack.pop()
            for label, child in (node.children or {}).items():
                labels.append(label)
                parents.append(index)
                members.append(child.member)
                stack.append((len(members) - 1, child))
        return _trie, (labels, parents, members)

    def labels(self) -> Iterator[Label]:
        """The label of every node: each label that occurs in some trace of the set."""
        stack = [self._root]
        while stack:
            node = stack.pop()
            if node.children:
                yield from node.children
                stack.extend(node.children.values())

    def __repr__(self) -> str:
        return f"TraceTrie(<{self._len} traces>)"


def _trie(labels: list[Label], parents: list[int], members: list[bool]) -> TraceTrie:
    """A :class:`TraceTrie` from its ``__reduce__`` form (node k + 1: ``labels[k]`` below
    node ``parents[k]``; node 0 the root)."""
    out = TraceTrie()
    nodes = [out._root]
    out._root.member = members[0]
    for label, parent, member in zip(labels, parents, members[1:], strict=True):
        node = _Node()
        node.member = member
        up = nodes[parent]
        if up.children is None:
            up.children = {}
        up.children[label] = node
        nodes.append(node)
    out._len = sum(members)
    return out


@dataclass
class TraceSet:
    """Goal and incomplete example traces of one agent (or of the team, for a global RM).

    ``propositions``: if given, the fixed proposition set; a trace using any other
    proposition is rejected. Otherwise the set grows with the traces (:attr:`observed`).
    ``incomplete`` is a :class:`TraceTrie` (any set of traces given is turned into one).
    """

    propositions: tuple[str, ...] | None = None
    goal: set[Trace] = field(default_factory=set)
    incomplete: TraceTrie = field(default_factory=TraceTrie)

    def __post_init__(self) -> None:
        if not isinstance(self.incomplete, TraceTrie):
            self.incomplete = TraceTrie(self.incomplete)

    def copy(self) -> TraceSet:
        """An independent copy (the incomplete traces' trie copied node by node)."""
        return TraceSet(self.propositions, set(self.goal), self.incomplete.copy())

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
        self.incomplete.add_prefixes(trace)  # O(len(trace)): the trie shares them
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
        seen = {p for t in self.goal for label in t for p in label}
        seen.update(p for label in self.incomplete.labels() for p in label)
        return tuple(sorted(seen))

    def __len__(self) -> int:
        return len(self.goal) + len(self.incomplete)

    def __iter__(self) -> Iterator[tuple[str, Trace]]:
        """``(outcome, trace)`` pairs in a deterministic order (goal traces first)."""
        for t in sorted(self.goal, key=_order):
            yield "goal", t
        for t in self.incomplete.ordered():  # sorted(..., key=_order), one at a time
            yield "incomplete", t

    # -- files ------------------------------------------------------------------------------
    def lines(self, only: Sequence[str] = OUTCOMES) -> Iterator[str]:
        """The JSON Lines of :meth:`dumps`, one at a time (each ends with a newline)."""
        for o, t in self:
            if o in only:
                yield json.dumps({"outcome": o, "labels": [sorted(lab) for lab in t]}) + "\n"

    def dumps(self, only: Sequence[str] = OUTCOMES) -> str:
        return "".join(self.lines(only))

    def save(self, path: str | Path) -> None:
        """Write JSON Lines atomically (a temp file renamed into place)."""
        path = Path(path)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as f:
                f.writelines(self.lines())
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise

    @classmethod
    def loads(cls, text: str, source: str = "<traces>",
              propositions: Sequence[str] | None = None) -> TraceSet:
        """Parse JSON Lines (the module docstring); every problem is one :class:`TraceError`
        that names ``source`` and the line (lines end at line feeds, CR LF pairs and lone
        carriage returns only, as editors count them)."""
        ts = cls(tuple(propositions) if propositions is not None else None)
        for lineno, raw in enumerate(text_lines(text), start=1):
            if not raw.strip():
                continue
            where = f"{source}:{lineno}"
            try:
                obj = json.loads(raw)
            except json.JSONDecodeError as e:
                raise TraceError(f"{where}: not valid JSON: {e.msg} (column {e.colno})") from e
            except RecursionError:
                raise TraceError(f"{where}: not valid JSON: nested too deeply") from None
            except ValueError as e:  # e.g. an integer past int()'s digit limit
                raise TraceError(f"{where}: not valid JSON: {e}") from None
            if not isinstance(obj, dict) or set(obj) - {"outcome", "labels"}:
                raise TraceError(f'{where}: expected {{"outcome": ..., "labels": [...]}}, '
                                 f"got {raw.strip()[:60]}")
            if obj.get("outcome") not in OUTCOMES:
                raise TraceError(f"{where}: outcome must be 'goal' or 'incomplete', "
                                 f"got {_shown(obj.get('outcome'))}")
            labels = obj.get("labels")
            if not isinstance(labels, list) or not all(
                isinstance(lab, list) and all(isinstance(p, str) and p for p in lab)
                for lab in labels
            ):
                raise TraceError(f"{where}: labels must be a list of lists of proposition "
                                 "names, e.g. [[], [\"by\"]]")
            for t, lab in enumerate(labels):
                for p in lab:
                    if not NAME_RE.match(p):
                        raise TraceError(
                            f"{where}: label {t} has an invalid proposition name {_shown(p)} "
                            "(expected letters, digits and _, not starting with a digit)")
            try:
                ts.add(obj["outcome"], labels)
            except TraceError as e:
                raise TraceError(f"{where}: {e}") from None
        return ts

    @classmethod
    def load(cls, path: str | Path, propositions: Sequence[str] | None = None) -> TraceSet:
        try:
            data = Path(path).read_bytes()
        except OSError as e:
            raise TraceError(f"{path}: cannot read trace file: {e.strerror}") from e
        return cls.loads(_decoded(data, path), str(path), propositions)


def _decoded(data: bytes, path: str | Path) -> str:
    """``data`` as UTF-8, else a TraceError naming the file, line and column."""
    try:
        return read_text(data)
    except UnicodeDecodeError as e:
        line, col, byte = undecodable(data, e)
        raise TraceError(f"{path}:{line}: not UTF-8 text ({byte} at column {col})") from None


_repr = reprlib.Repr()
_repr.maxlevel, _repr.maxstring, _repr.maxother, _repr.maxlist = 2, 40, 40, 6


def _shown(value: Any) -> str:
    """A short repr of a value read from a file, for an error message."""
    return _repr.repr(value)


def misfits(rm: RewardMachine, traces: TraceSet) -> tuple[list[Trace], list[Trace]]:
    """The goal traces whose traversal by ``rm`` does not end in uA, and the incomplete
    traces whose traversal does; ``rm`` fits the examples when both lists are empty.

    The incomplete traces are walked down their trie (:class:`TraceTrie`), one ``delta_u``
    per node, however many traces share it, and every ``(state, label)`` is asked of
    ``delta_u`` once (``all(rm.accepts(t) ...)`` over ThreeButtons' 70,000 incomplete
    prefixes: seconds).
    """
    step: dict[tuple[str, Label], str] = {}

    def move(u: str, label: Label) -> str:
        v = step.get((u, label))
        if v is None:
            v = step[u, label] = rm.delta_u(u, label)
        return v

    wrong_goal = []
    for t in traces.goal:
        u = rm.u0
        for label in t:
            u = move(u, label)
        if u != rm.uA:
            wrong_goal.append(t)
    trie = traces.incomplete
    if not isinstance(trie, TraceTrie):
        trie = TraceTrie(trie)
    wrong_incomplete: list[Trace] = []
    path: list[Label] = []
    stack: list[tuple[int, Label | None, _Node, str]] = [(0, None, trie._root, rm.u0)]
    while stack:
        depth, label, node, u = stack.pop()
        del path[depth:]
        if label is not None:
            path.append(label)
            u = move(u, label)
        if node.member and u == rm.uA:
            wrong_incomplete.append(tuple(path))
        if node.children:
            stack.extend((depth + (label is not None), lab, child, u)
                         for lab, child in node.children.items())
    return sorted(wrong_goal, key=_order), sorted(wrong_incomplete, key=_order)


def _order(trace: Trace) -> tuple:
    return (len(trace), [sorted(label) for label in trace])
