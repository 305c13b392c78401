"""What a run's pictures show, without rerun: the colours, an RM laid out as a graph, a
metrics row as scalar paths, and an episode frame's door state and caption. Shared by
``deeprm.recording`` (Rerun) and ``deeprm.replay`` (PNG / GIF)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from deeprm.rm.machine import RewardMachine

AGENT_RGB = [(31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189),
             (140, 86, 75), (227, 119, 194), (127, 127, 127), (188, 189, 34), (23, 190, 207)]
DOOR_RGB = {"yellow": (230, 190, 0), "green": (40, 160, 60), "red": (210, 40, 40)}
WALL_RGB, FLOOR_RGB, RENDEZVOUS_RGB = (50, 50, 60), (245, 245, 240), (150, 90, 200)
STATE_RGB, START_RGB, ACCEPT_RGB = (200, 200, 200), (110, 160, 230), (90, 190, 110)
FORMULA_RGB, CURRENT_RGB = (255, 255, 255), (255, 140, 0)


def agent_rgb(i: int) -> tuple[int, int, int]:
    return AGENT_RGB[i % len(AGENT_RGB)]


def metric_values(row: dict[str, Any]) -> dict[str, float | None]:
    """A metrics.jsonl row as scalar paths: ``loss``, ``epsilon/agent1``, ... (not ``step``)."""
    out: dict[str, float | None] = {}
    for key, value in row.items():
        if key == "step":
            continue
        if isinstance(value, list | tuple):
            out.update({f"{key}/agent{i + 1}": _num(v) for i, v in enumerate(value)})
        else:
            out[key] = _num(value)
    return out


def _num(value: Any) -> float | None:
    return float(value) if isinstance(value, int | float) else None


@dataclass
class Graph:
    """An RM drawn as a graph: its states, then one small node per edge holding its formula."""

    ids: list[str]
    labels: list[str]
    positions: list[tuple[float, float]]
    colours: list[tuple[int, int, int]]
    radii: list[float]
    edges: list[tuple[str, str]]
    n_states: int


def rm_graph(rm: RewardMachine) -> Graph:
    """Layered layout: a state's column is its BFS depth from u0, uA in the last column."""
    depth = {rm.u0: 0}
    frontier = [rm.u0]
    while frontier:
        nxt = []
        for s in frontier:
            for e in rm.edges:
                if e.src == s and e.dst not in depth:
                    depth[e.dst] = depth[s] + 1
                    nxt.append(e.dst)
        frontier = nxt
    deepest = max([depth.get(s, 0) for s in rm.states if s != rm.uA] + [0])
    for s in rm.states:
        depth.setdefault(s, deepest + 1)
    depth[rm.uA] = deepest + 1
    columns: dict[int, list[str]] = {}
    for s in rm.states:
        columns.setdefault(depth[s], []).append(s)
    pos: dict[str, tuple[float, float]] = {}
    for d, names in columns.items():
        for k, s in enumerate(names):
            pos[s] = (220.0 * d, 140.0 * (k - (len(names) - 1) / 2))
    g = Graph(list(rm.states), [], [pos[s] for s in rm.states], [], [], [], len(rm.states))
    for s in rm.states:
        mark = " (start)" if s == rm.u0 else " (accept)" if s == rm.uA else ""
        g.labels.append(s + mark)
        g.colours.append(START_RGB if s == rm.u0 else ACCEPT_RGB if s == rm.uA else STATE_RGB)
        g.radii.append(18.0)
    seen: dict[tuple[str, str], int] = {}
    for k, e in enumerate(rm.edges):
        (x0, y0), (x1, y1) = pos[e.src], pos[e.dst]
        j = seen[e.src, e.dst] = seen.get((e.src, e.dst), -1) + 1
        norm = max(((x1 - x0) ** 2 + (y1 - y0) ** 2) ** 0.5, 1e-9)
        off = 25.0 + 35.0 * j  # to the left of the edge's direction: a reverse edge is apart
        node = f"e{k}"
        g.ids.append(node)
        g.labels.append(e.formula_str)
        g.positions.append(((x0 + x1) / 2 - off * (y1 - y0) / norm,
                            (y0 + y1) / 2 + off * (x1 - x0) / norm))
        g.colours.append(FORMULA_RGB)
        g.radii.append(4.0)
        g.edges += [(e.src, node), (node, e.dst)]
    return g


def door_open(episode: dict[str, Any], colour: str, t: int) -> bool:
    """Whether the door of ``colour`` is open at ``t``: its button's team flag is set."""
    names = episode.get("flag_names") or []
    flags = episode.get("flags") or []
    if colour not in names or t >= len(flags):
        return False
    return bool(flags[t][names.index(colour)])


def frame_text(episode: dict[str, Any], t: int) -> str:
    """``t``, the team label and each agent's RM state name at ``t`` (one line each)."""
    labels = episode.get("labels") or []
    label = labels[t] if t < len(labels) else []
    states = [rm["states"][u] for rm, u in zip(episode["rms"], episode["rm_states"][t],
                                                strict=True)]
    outcome = "success" if episode.get("success") else "failure"
    return (f"t = {t} / {len(episode['positions']) - 1} (step {episode.get('step')}, "
            f"{outcome} in {episode.get('steps')} steps)\n"
            f"label: {{{', '.join(label)}}}\n"
            + "  ".join(f"A{i + 1}: {s}" for i, s in enumerate(states)))
