"""The CNF of ``induction.sat``'s question, "is there an RM with n states?", for
single-event traces (the variables and clauses are described in that module's docstring);
``induction.search`` searches it."""

from __future__ import annotations

from collections.abc import Callable

from pysat.card import CardEnc, EncType
from pysat.formula import IDPool

NODE_STATES = ("at-least-one", "exactly-one")  # how many x(v, u) a tree node may hold
# the suffix pairs encode takes, at most, per tree node: their clauses (pairs x (n-1)) then
# number at most 12/n times the transition clauses (nodes x (n-1) x n), where unbounded they
# grow with the square of the tree (tb-global-walk: 5.4 pairs a node from 3,000 walks, 18
# from 10,000, 53 from 30,000; every case of benchmarks/induction.py has at most 10.4)
PAIRS_PER_NODE = 12


def encode(parent: list[int], via: list[int], accept: set[int], k: int, n: int,
           symmetry: str = "bfs", node_states: str = "at-least-one",
           suffix_pairs: bool = True, shared: bool = True, unread_stay: bool = True
           ) -> tuple[list[list[int]], IDPool]:
    """The CNF (a list of clauses) and its variable pool for ``n`` states; ``node_states``:
    at least one ``x(v, u)`` per node (the default) or exactly one (module docstring);
    ``suffix_pairs`` (the default): no state holds both nodes of a :func:`pairs_of` pair,
    up to ``PAIRS_PER_NODE`` pairs a tree node; ``shared`` (the default): the nodes of
    one :func:`subtree_classes` class share their ``x`` (at least one state a node and
    the breadth-first order or none only: ``x(v, u)`` then says that some node of ``v``'s
    class is in ``u``); ``unread_stay`` (the default): an event that no tree node in
    ``u`` reads leaves ``u`` where it is (:func:`unread_stays`)."""
    if node_states not in NODE_STATES:
        raise ValueError(f"node_states must be one of {', '.join(NODE_STATES)}, "
                         f"got {node_states!r}")
    pool, clauses = IDPool(), []
    final, nonfinal = n - 1, range(n - 1)

    def x(v: int, u: int) -> int:
        return pool.id(("x", v, u))

    def d(u: int, a: int, w: int) -> int:
        return pool.id(("d", u, a, w))

    def exactly_one(lits: list[int]) -> None:
        clauses.extend(CardEnc.equals(lits=lits, bound=1, vpool=pool,
                                      encoding=EncType.seqcounter).clauses)

    nodes = len(parent)
    merge = shared and node_states == "at-least-one" and symmetry != "first-use"
    cls = subtree_classes(parent, via, accept) if merge else list(range(nodes))
    accepting = {cls[v] for v in accept}
    for s in range(max(cls) + 1):
        if s in accepting:
            clauses.append([x(s, final)])
        elif node_states == "exactly-one":
            exactly_one([x(s, u) for u in nonfinal])
        else:
            clauses.append([x(s, u) for u in nonfinal])
    clauses.append([x(cls[0], 0)])
    for u in nonfinal:
        for a in range(k):
            exactly_one([d(u, a, w) for w in range(n)])
        for w in range(n):
            if w != u:
                lits = [d(u, a, w) for a in range(k)]
                clauses.extend(CardEnc.atmost(lits=lits, bound=1, vpool=pool,
                                              encoding=EncType.pairwise).clauses)
    for p, a, c in sorted({(cls[parent[c]], via[c], cls[c]) for c in range(1, nodes)}):
        for u in nonfinal:
            for w in range(n):
                if (w == final) != (c in accepting):
                    clauses.append([-x(p, u), -d(u, a, w)])  # c's kind forbids w
                else:
                    clauses.append([-x(p, u), -d(u, a, w), x(c, w)])
    if unread_stay:
        clauses += unread_stays(parent, via, cls, k, n, x, d)
    if suffix_pairs:
        pairs = pairs_of(parent, via, accept, limit=PAIRS_PER_NODE * nodes)
        pairs = {(min(cls[v], cls[w]), max(cls[v], cls[w])) for v, w in pairs}
        clauses += [[-x(v, u), -x(w, u)] for v, w in sorted(pairs) for u in nonfinal]
    if symmetry == "bfs":
        clauses += bfs_order(pool, d, k, n)
    elif symmetry == "first-use":
        clauses += first_use_order(pool, x, [v for v in range(nodes) if v not in accept], n)
    elif symmetry != "none":
        raise ValueError(f"symmetry must be bfs, first-use or none, got {symmetry!r}")
    return clauses, pool


def unread_stays(parent: list[int], via: list[int], cls: list[int], k: int, n: int,
                 x: Callable[[int, int], int], d: Callable[[int, int, int], int]
                 ) -> list[list[int]]:
    """``d(u, a, u) | x(p1, u) | x(p2, u) | ...`` over the (classes of) tree nodes ``p``
    that read ``a``: where no node in ``u`` reads ``a``, ``a`` leaves ``u`` where it is.

    Such a transition is a don't-care: the examples never see it. Left free, it lets one
    run of the tree over the states be written with several numberings, each in
    breadth-first order for some choice of the don't-cares, and a refutation must then
    refute each. The clauses keep every answer: in any RM that fits the examples, making
    every unread transition a stay changes no node's run, and numbering the states in
    breadth-first order afterwards keeps them stays (unused states stay on every event as
    it is). Measured: 5-16% fewer conflicts on most refutations (docs/decisions.md)."""
    readers: dict[int, set[int]] = {}
    for c in range(1, len(parent)):
        readers.setdefault(via[c], set()).add(cls[parent[c]])
    return [[d(u, a, u)] + [x(p, u) for p in sorted(readers.get(a, ()))]
            for u in range(n - 1) for a in range(k)]


def subtree_classes(parent: list[int], via: list[int], accept: set[int]) -> list[int]:
    """Each tree node's class, numbered in the order of the classes' first nodes (the
    root's is 0): two nodes are in one class where the same events lead from them to
    nodes of the same kinds, all the way down (equal subtrees, kinds included). The
    examples constrain a node's state only through its subtree, so the nodes of a class
    can share their variables: ``x(v, u)`` then says that some node of ``v``'s class is
    in ``u``, and each of those states must fit the subtree. Children are numbered after
    their parents (``PrefixTree``'s order)."""
    nodes = len(parent)
    below: list[list[tuple[int, int]]] = [[] for _ in range(nodes)]
    key_of, table = [0] * nodes, {}
    for v in range(nodes - 1, -1, -1):
        key_of[v] = table.setdefault((v in accept, tuple(sorted(below[v]))), len(table))
        if v:
            if parent[v] >= v:
                raise ValueError(f"tree node {v}'s parent {parent[v]} is not numbered "
                                 f"before it")
            below[parent[v]].append((via[v], key_of[v]))
    number: dict[int, int] = {}
    return [number.setdefault(key, len(number)) for key in key_of]


def pairs_of(parent: list[int], via: list[int], accept: set[int],
             limit: float | None = None) -> set[tuple[int, int]]:
    """Pairs ``(v, w)``, ``v < w``, of tree nodes that no RM puts in one state: the same
    two or more events take one of them to a goal node and the other to a node that is
    not one (an incomplete example, never in uA). An RM in one state at both would go on
    to one state at both ends. Suffixes of one event are left out: for those the
    transition clauses already tell the two nodes apart by unit propagation.

    Goal nodes and the other nodes are walked up together, grouped by the events read
    backwards from their ends (a joint suffix trie), so each group costs its size once.

    ``limit``: at most that many pairs. A group whose pairs would pass it adds none (any
    subset of the pairs keeps every answer); the walk goes on to the smaller groups above
    it, so the cost stays that of the walk."""
    pairs: set[tuple[int, int]] = set()
    # a group: ancestors of goal nodes and of other nodes, `depth` events up from their
    # ends, along the same events
    ends = range(1, len(parent))
    stack = [([g for g in ends if g in accept], [z for z in ends if z not in accept], 0)]
    while stack:
        goals, others, depth = stack.pop()
        if depth >= 2 and (limit is None or len(pairs) + len(goals) * len(others) <= limit):
            pairs.update((min(v, w), max(v, w)) for v in goals for w in others if v != w)
        up: dict[int, tuple[list[int], list[int]]] = {}
        for side, group in enumerate((goals, others)):
            for v in group:
                if v > 0:  # the root has no event above it
                    up.setdefault(via[v], ([], []))[side].append(parent[v])
        stack += [(vs, ws, depth + 1) for vs, ws in up.values() if vs and ws]
    return pairs


def bfs_order(pool: IDPool, d: Callable[[int, int, int], int], k: int, n: int
              ) -> list[list[int]]:
    """rm.lp's ``firstuse = 0`` over the non-final states 1 .. n-2."""
    inner = range(n - 1)
    clauses = []

    def t(u: int, w: int) -> int:  # some event takes u to w
        return pool.id(("t", u, w))

    def par(w: int, u: int) -> int:  # u is w's smallest predecessor
        return pool.id(("par", w, u))

    def used(w: int) -> int:
        return pool.id(("used", w))

    for u in inner:
        for w in inner:
            if u != w:
                events = [d(u, a, w) for a in range(k)]
                clauses += [[-t(u, w)] + events] + [[-e, t(u, w)] for e in events]
    for w in range(1, n - 1):
        for u in range(w):
            clauses += [[-par(w, u), t(u, w)], [par(w, u), -t(u, w)] + [t(j, w) for j in range(u)]]
            clauses += [[-par(w, u), -t(j, w)] for j in range(u)]
        clauses += [[-used(w)] + [par(w, u) for u in range(w)]]
        clauses += [[used(w), -par(w, u)] for u in range(w)]
        # an unused state has no edges in or out, and the states after it are unused too
        clauses += [[used(w), d(w, a, w)] for a in range(k)]
        clauses += [[used(w), -t(j, w)] for j in inner if j != w]
        if w + 1 < n - 1:
            clauses.append([used(w), -used(w + 1)])
            for u in range(w):
                clauses += [[-par(w, u), -par(w + 1, j)] for j in range(u)]  # parents ordered
                clauses += [[-par(w, u), -par(w + 1, u), -d(u, a, w), -d(u, b, w + 1)]
                            for a in range(k) for b in range(a)]  # siblings by event
    return clauses


def first_use_order(pool: IDPool, x: Callable[[int, int], int], order: list[int], n: int
                    ) -> list[list[int]]:
    """rm.lp's ``firstuse = 1``: a node of ``order`` may be in u > 1 only if an earlier one
    is in u - 1."""
    clauses = []

    def y(i: int, u: int) -> int:  # some node among order[: i + 1] is in u
        return pool.id(("y", i, u))

    for i, v in enumerate(order):
        for u in range(1, n - 1):
            clauses.append([-x(v, u), y(i, u)])
            if i:
                clauses += [[-y(i - 1, u), y(i, u)], [-y(i, u), y(i - 1, u), x(v, u)]]
            else:
                clauses.append([-y(i, u), x(v, u)])
            if u > 1:
                clauses.append([-x(v, u)] + ([y(i - 1, u - 1)] if i else []))
    return clauses
