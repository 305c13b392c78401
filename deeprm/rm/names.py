"""Names and formulas of reward machines: what a valid name is, how literals are parsed, and
the canonical form of a conjunction.

The checks are cached (``functools.lru_cache``; errors are never cached): an RM is built again
and again (decoding a model, projecting, LearnRM's two-state calls) over the same few
proposition tuples and formulas, and these checks were most of its construction time.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from functools import cache, lru_cache, wraps
from typing import TypeVar

from deeprm.rm.errors import RMError

NAME_RE = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
CACHE_SIZE = 4096  # checked formulas and name tuples kept (RMs are built often, from few)
T = TypeVar("T")


def _cached(check: Callable[..., T]) -> Callable[..., T]:
    """``check`` behind an LRU cache; unhashable arguments (which ``check`` then rejects with
    its RMError) go around it."""
    cached = lru_cache(maxsize=CACHE_SIZE)(check)

    @wraps(check)
    def call(*args: object) -> T:
        try:
            return cached(*args)
        except TypeError:
            return check(*args)

    return call


@cache
def natural_key(name: str) -> tuple[str | int, ...]:
    """Sort key that orders ``r2`` before ``r10``."""
    return tuple(_number(c) if i % 2 else c for i, c in enumerate(re.split(r"(\d+)", name)))


def _number(digits: str) -> int:
    """``int(digits)``, also past int()'s limit on the digits of one conversion (4300)."""
    out = 0
    for i in range(0, len(digits), 4000):
        chunk = digits[i : i + 4000]
        out = out * 10 ** len(chunk) + int(chunk)
    return out


def check_name(kind: str, name: object, field_name: str | None = None) -> str:
    """``name`` if it is a valid state/proposition name (an identifier), else RMError."""
    if not isinstance(name, str) or not NAME_RE.match(name):
        raise RMError(
            f"invalid {kind} name {name!r} (expected letters, digits and _)", field=field_name
        )
    return name


def parse_literal(literal: str) -> tuple[str, bool]:
    """``"!p"`` -> ``("p", False)``, ``"p"`` -> ``("p", True)``."""
    if not isinstance(literal, str):
        raise RMError(f"invalid literal {literal!r} (expected a string 'p' or '!p')")
    literal = literal.strip()
    positive = not literal.startswith("!")
    name = literal if positive else literal[1:].strip()
    if not NAME_RE.match(name):
        raise RMError(f"invalid literal {literal!r} (expected 'p' or '!p')")
    return name, positive


@_cached
def canonical_formula(literals: tuple[str, ...]
                       ) -> tuple[tuple[str, ...], frozenset[str], frozenset[str]]:
    """``(formula, positives, negatives)`` of a conjunction given as literals: positive
    literals, then negated ones, each in natural order, without duplicates; RMError if it is
    empty, contradictory or has no positive literal (errors are not cached)."""
    parsed = [parse_literal(lit) for lit in literals]
    pos = frozenset(n for n, positive in parsed if positive)
    neg = frozenset(n for n, positive in parsed if not positive)
    if not parsed:
        raise RMError("empty formula")
    if pos & neg:
        p = min(pos & neg, key=natural_key)
        raise RMError(f"contradictory formula ({p} and !{p})")
    if not pos:
        raise RMError(
            f"formula '{' & '.join(lit.strip() for lit in literals)}' has no positive literal "
            "(every edge needs one, so that the empty label never moves an RM)"
        )
    formula = tuple(sorted(pos, key=natural_key)) + tuple(
        "!" + n for n in sorted(neg, key=natural_key)
    )
    return formula, pos, neg


@_cached
def checked_names(kind: str, names: tuple[str, ...]) -> tuple[str, ...]:
    """``names`` if all are valid and distinct, else RMError (errors are not cached; an RM is
    built over the same few name tuples again and again)."""
    seen: set[str] = set()
    for name in names:
        check_name(kind, name, f"{kind}s")
        if name in seen:
            raise RMError(f"duplicate {kind} {name!r}", field=f"{kind}s")
        seen.add(name)
    return names
