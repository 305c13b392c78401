"""Reward machines M = <U, P, u0, uA, delta_u, delta_r> (paper Sec. 2.2).

An RM is a finite set of states U with an initial state u0 and a final state uA, over a set of
propositions P. Edges are labelled with *formulas*: conjunctions of literals, a literal being a
proposition ``p`` or its negation ``!p``. A label L (a set of propositions, the propositions that
hold at one step) satisfies a formula when every positive literal is in L and no negated one is.

* ``delta_u(u, L)`` is the target of the unique edge out of ``u`` whose formula L satisfies; if
  there is none, the RM stays in ``u``. Determinism is checked when an RM is built: two edges
  leaving one state must contradict each other (some ``p`` positive in one and ``!p`` in the
  other), otherwise some label would satisfy both.
* Every edge has at least one positive literal, so the empty label never moves an RM (and can be
  dropped from traces), and there are no self-loop edges (staying is implicit).
* uA has no outgoing edges, and ``delta_r(u, u') = 1`` exactly when ``u != uA`` and ``u' = uA``.
* A trace ``lambda = <L_0, ..., L_n>`` is traversed as ``v_0 = u0, v_{i+1} = delta_u(v_i, L_i)``;
  it is a goal trace of the RM when ``v_{n+1} = uA`` and an incomplete trace otherwise.

**Set vs sequential semantics.** The paper (and the formulas above) read a label as a set. The
original code of Neary et al. instead feeds the events of one label to the RM one after another
as singleton labels. The two differ only when a label holds several events, e.g. ThreeButtons'
team environment can emit ``{a2br, a3br}`` in one step: from u2 the global RM's edges are
``a2br & !a3br`` and ``a3br & !a2br``, so in set semantics the label satisfies neither and the RM
stays in u2, while sequentially it goes u2 -> u3 -> u5. Pass ``sequential=True`` for the original
behaviour: the events are applied in the label's order if it is a list or tuple, else in the RM's
proposition order, and the reward is collected if uA is entered at any point.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field, replace

from deeprm.rm.errors import RMError, name_list, unknown
from deeprm.rm.names import canonical_formula, checked_names, natural_key

Label = frozenset[str]

@dataclass(frozen=True)
class Edge:
    """An edge ``src -> dst`` taken when the label satisfies ``formula``.

    ``formula`` is a conjunction of literals such as ``("a2lr", "!br")``; a string
    ``"a2lr & !br"`` is accepted too. It is stored canonically: positive literals, then negated
    ones, each in natural order, without duplicates.
    """

    src: str
    dst: str
    formula: tuple[str, ...]
    positives: frozenset[str] = field(init=False, repr=False, compare=False)
    negatives: frozenset[str] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        formula = self.formula
        if isinstance(formula, str):
            literals = tuple(formula.split("&")) if formula.strip() else ()
        else:
            literals = formula if type(formula) is tuple else tuple(formula)
        canonical, pos, neg = canonical_formula(literals)  # cached: RMs are built often
        object.__setattr__(self, "formula", canonical)
        object.__setattr__(self, "positives", pos)
        object.__setattr__(self, "negatives", neg)

    def satisfied_by(self, label: Label) -> bool:
        """Whether the label (a set of propositions) satisfies the formula."""
        return self.positives <= label and self.negatives.isdisjoint(label)

    def overlaps(self, other: Edge) -> bool:
        """Whether some label satisfies both formulas (no literal of one contradicts the other)."""
        return self.positives.isdisjoint(other.negatives) and other.positives.isdisjoint(
            self.negatives
        )

    @property
    def formula_str(self) -> str:
        return " & ".join(self.formula)

    def __str__(self) -> str:
        return f"{self.src} -> {self.dst} : {self.formula_str}"


@dataclass(frozen=True, repr=False)
class RewardMachine:
    """A deterministic RM; see the module docstring for the semantics.

    ``states`` lists U (u0 first and uA last by convention). ``edges`` are stored sorted by
    source, target and formula, so that machines with the same edges compare equal.
    """

    propositions: tuple[str, ...]
    states: tuple[str, ...]
    u0: str
    uA: str
    edges: tuple[Edge, ...]
    _index: dict[str, int] = field(init=False, compare=False)
    _out: dict[str, tuple[Edge, ...]] = field(init=False, compare=False)

    def __post_init__(self) -> None:
        props = self._names("proposition", self.propositions)
        states = self._names("state", self.states)
        index = {s: i for i, s in enumerate(states)}
        u0, uA = self.u0, self.uA
        if u0 not in index or uA not in index:
            name, value = ("initial", u0) if u0 not in index else ("final", uA)
            raise RMError(f"{name} state: {unknown('state', value, states)}", field=name)
        if u0 == uA:
            raise RMError(f"the initial and final states must differ ({u0})", field="final")
        edges = tuple(self.edges)
        if edges:
            out: dict[str, list[Edge]] = {s: [] for s in states}
            known = set(props)
            for edge in edges:
                self._check_edge(edge, index, known, props)
                for other in out[edge.src]:
                    if edge.overlaps(other):
                        raise RMError(
                            f"non-deterministic: edges '{other}' and '{edge}' leave {edge.src} "
                            "and a label can satisfy both (make one formula negate a positive "
                            "literal of the other)",
                            edges=(other, edge),
                        )
                out[edge.src].append(edge)
            if len(edges) > 1:
                edges = tuple(sorted(edges, key=lambda e: (index[e.src], index[e.dst],
                                                           e.formula)))
            out_ = {s: tuple(es) for s, es in out.items()}
        else:
            edges, out_ = (), dict.fromkeys(states, ())
        set_ = object.__setattr__  # the dataclass is frozen
        set_(self, "propositions", props)
        set_(self, "states", states)
        set_(self, "edges", edges)
        set_(self, "_index", index)
        set_(self, "_out", out_)

    @staticmethod
    def _names(kind: str, names: Sequence[str]) -> tuple[str, ...]:
        if isinstance(names, str):
            raise RMError(
                f"{kind}s: expected a sequence of names, got the string {names!r}", field=f"{kind}s"
            )
        return checked_names(kind, tuple(names))

    def _check_edge(
        self, edge: Edge, index: dict[str, int], known: set[str], props: tuple[str, ...]
    ) -> None:
        if not isinstance(edge, Edge):
            raise RMError(f"expected an Edge, got {edge!r}")
        for end in (edge.src, edge.dst):
            if end not in index:
                raise RMError(unknown("state", end, tuple(index)), edges=(edge,))
        if not (edge.positives <= known and edge.negatives <= known):
            name = min((edge.positives | edge.negatives) - known, key=natural_key)
            raise RMError(f"edge '{edge}': {unknown('proposition', name, props)}", edges=(edge,))
        if edge.src == self.uA:
            raise RMError(f"edge '{edge}' leaves the final state {self.uA}", edges=(edge,))
        if edge.src == edge.dst:
            raise RMError(f"self-loop edge '{edge}' (staying is implicit)", edges=(edge,))

    @classmethod
    def single_edge(cls, propositions: tuple[str, ...], edge: Edge | None) -> RewardMachine:
        """The RM {u0, uA} with at most the one edge ``u0 -> uA`` (a two-state RM learnt
        without a solver). Valid by construction once the names are (checked), so it skips
        the general constructor's determinism and structure checks: LearnRM's most common
        call returns it, in microseconds."""
        props = cls._names("proposition", propositions)
        if edge is not None and not (edge.src == "u0" and edge.dst == "uA"
                                     and edge.positives.issubset(props)
                                     and edge.negatives.issubset(props)):
            raise RMError(f"single_edge: '{edge}' is not an edge u0 -> uA over {props}")
        edges = () if edge is None else (edge,)
        rm = object.__new__(cls)
        rm.__dict__.update(propositions=props, states=("u0", "uA"), u0="u0", uA="uA",
                           edges=edges, _index={"u0": 0, "uA": 1},
                           _out={"u0": edges, "uA": ()})  # frozen: the fields set directly
        return rm

    @classmethod
    def trivial(cls, propositions: Sequence[str]) -> RewardMachine:
        """The RM {u0, uA} without edges (paper Alg. 1, InitializeRM): no trace is a goal trace."""
        return cls(tuple(propositions), ("u0", "uA"), "u0", "uA", ())

    # -- structure -----------------------------------------------------------------------------
    @property
    def n_states(self) -> int:
        return len(self.states)

    def index(self, u: str) -> int:
        """Position of state ``u`` in ``states``."""
        try:
            return self._index[u]
        except KeyError:
            raise RMError(unknown("state", u, self.states)) from None

    def outgoing(self, u: str) -> tuple[Edge, ...]:
        """The edges leaving ``u``."""
        self.index(u)
        return self._out[u]

    def with_propositions(self, propositions: Sequence[str]) -> RewardMachine:
        """The same RM over ``propositions``, which must include all of ``self.propositions``."""
        wanted = set(propositions)
        missing = [p for p in self.propositions if p not in wanted]
        if missing:
            raise RMError(f"with_propositions: missing {name_list(missing)}")
        return replace(self, propositions=tuple(propositions))

    # -- semantics -----------------------------------------------------------------------------
    def delta_u(self, u: str, label: Iterable[str]) -> str:
        """delta_u(u, L): the target of the edge out of ``u`` that L satisfies, else ``u``."""
        label = label if isinstance(label, frozenset) else frozenset(label)
        for edge in self.outgoing(u):
            if edge.satisfied_by(label):
                return edge.dst
        return u

    def delta_r(self, u: str, u_next: str) -> float:
        """delta_r(u, u') = 1 when the transition enters uA, else 0."""
        return 1.0 if u != self.uA and u_next == self.uA else 0.0

    def _events(self, label: Iterable[str]) -> list[str]:
        if isinstance(label, (list, tuple)):
            return list(label)
        label = set(label)
        return [p for p in self.propositions if p in label]

    def step(self, u: str, label: Iterable[str], sequential: bool = False) -> tuple[str, float]:
        """``(u', r)`` after observing ``label`` in ``u``; see the module docstring for modes."""
        if not sequential:
            u_next = self.delta_u(u, label)
        else:
            u_next = u
            for event in self._events(label):
                if u_next == self.uA:
                    break
                u_next = self.delta_u(u_next, (event,))
        return u_next, self.delta_r(u, u_next)

    def traverse(self, trace: Iterable[Iterable[str]], sequential: bool = False) -> list[str]:
        """The traversal ``[v_0, ..., v_n]`` (``len(trace) + 1`` states) of a trace from u0."""
        states = [self.u0]
        for label in trace:
            states.append(self.step(states[-1], label, sequential)[0])
        return states

    def accepts(self, trace: Iterable[Iterable[str]], sequential: bool = False) -> bool:
        """Whether ``trace`` is a goal trace (its traversal ends in uA)."""
        return self.traverse(trace, sequential)[-1] == self.uA

    # -- display -------------------------------------------------------------------------------
    def __str__(self) -> str:
        """The RM in the text format (``deeprm.rm.io_text``): four headers, an edge a line."""
        lines = [f"propositions: {' '.join(self.propositions)}",
                 f"states: {' '.join(self.states)}", f"initial: {self.u0}",
                 f"final: {self.uA}", *(str(edge) for edge in self.edges)]
        return "\n".join(lines) + "\n"

    def __repr__(self) -> str:
        return (
            f"RewardMachine(states={self.n_states}, edges={len(self.edges)}, "
            f"propositions={self.propositions!r})"
        )
