"""Graphviz DOT export: ``dot -Tpdf`` draws an RM as in the paper's figures.

uA is a double circle, u0 is marked by an arrow from an invisible node, and each edge is labelled
with its formula (``∧`` for conjunction, ``¬`` for negation; ``ascii_only=True`` writes ``&`` and
``!``). Parallel edges between two states are drawn as one arrow whose label lists the formulas,
one a line (a disjunction).
"""

from __future__ import annotations

from deeprm.rm.machine import Edge, RewardMachine


def _quote(name: str) -> str:
    return '"' + name.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _label(edge: Edge, ascii_only: bool) -> str:
    if ascii_only:
        return edge.formula_str
    return " ∧ ".join("¬" + lit[1:] if lit.startswith("!") else lit for lit in edge.formula)


def to_dot(rm: RewardMachine, name: str = "rm", ascii_only: bool = False) -> str:
    """The RM as a DOT digraph called ``name``."""
    lines = [
        f"digraph {_quote(name)} {{",
        "  rankdir=LR;",
        "  node [shape=circle];",
        '  __start [shape=none, label="", width=0, height=0];',
    ]
    for state in rm.states:
        shape = " [shape=doublecircle]" if state == rm.uA else ""
        lines.append(f"  {_quote(state)}{shape};")
    lines.append(f"  __start -> {_quote(rm.u0)};")
    grouped: dict[tuple[str, str], list[str]] = {}
    for edge in rm.edges:
        grouped.setdefault((edge.src, edge.dst), []).append(_label(edge, ascii_only))
    for (src, dst), labels in grouped.items():
        label = _quote("\n".join(labels)).replace("\n", "\\n")
        lines.append(f"  {_quote(src)} -> {_quote(dst)} [label={label}];")
    lines.append("}")
    return "\n".join(lines) + "\n"
