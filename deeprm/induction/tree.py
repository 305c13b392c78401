"""The prefix tree of a trace set: how examples are grounded for the ASP encoding.

Every goal trace brings all its prefixes as incomplete examples, so raw examples repeat
heavily. Merged into one tree (one node per distinct stripped prefix), each node needs one
RM-state variable, not one per trace and time step:

* empty labels are dropped first (an empty label never moves an RM: every edge needs a
  positive literal);
* node kinds: ``accept`` (a goal trace ends here: the node is in uA), ``reject`` (an
  incomplete trace ends here: never in uA; since uA is absorbing, so are its ancestors);
* the subtree below an accepting node is pruned: an RM in uA stays there, so its
  descendants carry no information (an incomplete trace down there is a contradiction,
  which :class:`deeprm.induction.inducer.Inducer` reports).

Labels are interned: ``labels[k]`` is the k-th distinct non-empty label in the tree.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from deeprm.induction.traces import Label, Trace, TraceSet, _order, strip_empty

if TYPE_CHECKING:
    from deeprm.rm import RewardMachine


@dataclass
class PrefixTree:
    """Node 0 is the root (the empty prefix). ``children[n]`` maps a label id to a node."""

    labels: list[Label] = field(default_factory=list)
    parent: list[int] = field(default_factory=lambda: [-1])
    via: list[int] = field(default_factory=lambda: [-1])  # label id on the edge into a node
    depth: list[int] = field(default_factory=lambda: [0])
    children: list[dict[int, int]] = field(default_factory=lambda: [{}])
    accept: set[int] = field(default_factory=set)
    reject: set[int] = field(default_factory=set)
    # example traces ending at a node, per kind: weight[(node, "accept" | "reject")]
    weight: dict[tuple[int, str], int] = field(default_factory=dict)
    _label_id: dict[Label, int] = field(default_factory=dict)

    @property
    def n_nodes(self) -> int:
        return len(self.parent)

    def label_id(self, label: Label) -> int:
        if label not in self._label_id:
            self._label_id[label] = len(self.labels)
            self.labels.append(label)
        return self._label_id[label]

    def insert(self, trace: Trace) -> int:
        """The node of ``trace`` (already stripped), creating nodes as needed."""
        node = 0
        for label in trace:
            lid = self.label_id(label)
            nxt = self.children[node].get(lid)
            if nxt is None:
                nxt = self.n_nodes
                self.children[node][lid] = nxt
                self.parent.append(node)
                self.via.append(lid)
                self.depth.append(self.depth[node] + 1)
                self.children.append({})
            node = nxt
        return node

    def path(self, node: int) -> list[int]:
        """The nodes from the root's child down to ``node``."""
        out = []
        while node > 0:
            out.append(node)
            node = self.parent[node]
        return out[::-1]

    def marked_above(self, node: int, marks: set[int]) -> bool:
        """Whether a strict ancestor of ``node`` (the root excluded) is in ``marks``."""
        return any(n in marks for n in self.path(node)[:-1])

    def marked_below(self, node: int, marks: set[int]) -> bool:
        """Whether a strict descendant of ``node`` is in ``marks``."""
        stack = list(self.children[node].values())
        while stack:
            c = stack.pop()
            if c in marks:
                return True
            stack.extend(self.children[c].values())
        return False

    def states(self, rm: RewardMachine) -> list[str]:
        """The RM state of every node (nodes are numbered parents first)."""
        cache: dict[tuple[str, int], str] = {}
        out = [rm.u0]
        for c in range(1, self.n_nodes):
            key = (out[self.parent[c]], self.via[c])
            if key not in cache:
                cache[key] = rm.delta_u(key[0], self.labels[key[1]])
            out.append(cache[key])
        return out

    def examples(self) -> list[int]:
        """Every node where an example trace ends, shortest first."""
        return sorted(self.accept | self.reject, key=lambda n: (self.depth[n], n))

    def misclassified(self, rm: RewardMachine) -> list[int]:
        """Example nodes ``rm`` gets wrong, shortest first."""
        st = self.states(rm)
        bad = [n for n in self.accept if st[n] != rm.uA] + [n for n in self.reject
                                                           if st[n] == rm.uA]
        return sorted(bad, key=lambda n: (self.depth[n], n))


def build_tree(traces: TraceSet) -> PrefixTree:
    """The pruned prefix tree of ``traces`` in one go (the inducer grows its own tree
    trace by trace, to ground only what is new)."""
    tree = PrefixTree()
    goals = sorted({strip_empty(t) for t in traces.goal}, key=_order)
    for t in goals:
        node = tree.insert(t)
        tree.accept.add(node)
        tree.weight[node, "accept"] = tree.weight.get((node, "accept"), 0) + 1
    accepted = set(goals)
    for t in sorted({strip_empty(t) for t in traces.incomplete}, key=_order):
        if any(t[:k] in accepted for k in range(len(t) + 1)):
            continue  # below (or at) a goal node: a contradiction
        node = tree.insert(t)
        tree.reject.add(node)
        tree.weight[node, "reject"] = tree.weight.get((node, "reject"), 0) + 1
    return tree
