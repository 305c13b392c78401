"""Figures of finished (or unfinished) run directories, for the markdown tables.

Wall-clock comes from ``timing.jsonl``, whose ``wall_s`` restarts at 0 in a resumed session:
:func:`cumulative_wall` adds the sessions up (the work lost after the last checkpoint of a
killed session is not counted). Optima are the structured oracle's (exact on every map; the
tests of ``deeprm.envs.oracle`` check it against joint BFS where that runs).
"""

from __future__ import annotations

import json
import statistics
from collections.abc import Sequence
from functools import cache
from pathlib import Path

from deeprm.jsonl import read_jsonl

__all__ = ["read_jsonl", "cumulative_wall", "optimum", "run_stats", "failure", "group_stats"]


def cumulative_wall(timing: Sequence[dict]) -> dict[int, float]:
    """``step -> wall-clock seconds since the run started``, summing resumed sessions."""
    out, offset, last = {}, 0.0, 0.0
    for row in timing:
        if row["wall_s"] < last:  # a new session started from 0
            offset += last
        last = row["wall_s"]
        out[row["step"]] = offset + row["wall_s"]
    return out


@cache
def optimum(task: str) -> int | None:
    """Fewest team steps to the goal on ``task``'s map (None if it cannot be computed)."""
    from deeprm.envs.named import get_map
    from deeprm.envs.oracle import structured

    try:
        return structured(get_map(task))
    except Exception:
        return None


HOLD_WINDOW, HOLD_MIN = 10, 9  # held: 1.0 in at least 9 of the last 10 evaluations


def held_from(rows: Sequence[dict]) -> int | None:
    """The step from which a run holds team success, or None if it does not at its end.
    A run holds when its last evaluation is at 1.0 and its last ``HOLD_WINDOW``
    evaluations miss 1.0 at most ``HOLD_WINDOW - HOLD_MIN`` times; it holds from the first
    evaluation at 1.0 after which no ``HOLD_WINDOW`` consecutive evaluations miss more."""
    ok = [r["team_success"] >= 1.0 for r in rows]
    allowed = HOLD_WINDOW - HOLD_MIN

    def steady(tail: list[bool]) -> bool:
        return all(tail[j:j + HOLD_WINDOW].count(False) <= allowed for j in range(len(tail)))

    if not ok or not ok[-1] or ok[-HOLD_WINDOW:].count(False) > allowed:
        return None
    return next(rows[k]["step"] for k in range(len(ok)) if ok[k] and steady(ok[k:]))


def run_stats(run_dir: Path) -> dict | None:
    """What the tables need from one run directory (None without metrics)."""
    rows = read_jsonl(run_dir / "metrics.jsonl")
    if not rows:
        return None
    wall = cumulative_wall(read_jsonl(run_dir / "timing.jsonl"))
    first_row = next((r for r in rows if r["team_success"] >= 1.0), None)
    first = first_row["step"] if first_row is not None else None
    last, total = rows[-1], wall.get(rows[-1]["step"])
    summary = run_dir / "summary.json"
    inducer_s = (json.loads(summary.read_text()).get("inducer_seconds") if summary.exists()
                 else None)
    timing = read_jsonl(run_dir / "timing.jsonl")
    if inducer_s is None and timing:
        inducer_s = timing[-1]["inducer_seconds"]
    held = held_from(rows)
    return {"finished": summary.exists(), "step": last["step"],
            "held_step": held, "held_wall": wall.get(held) if held is not None else None,
            "first_step": first, "first_wall": wall.get(first) if first is not None else None,
            "first_team_steps": first_row["team_steps"] if first_row is not None else None,
            "final_success": last["team_success"], "final_steps": last["team_steps"],
            "rm_states": last["rm_states"], "inducer_calls": sum(last["inducer_calls"]),
            "inducer_s": sum(inducer_s or []), "wall_s": total,
            "steps_per_s": last["step"] / total if total else None}


def failure(run_dir: Path) -> str | None:
    """The error that ended an unfinished run without metrics (its train.log's last line)."""
    log = run_dir / "train.log"
    if (run_dir / "metrics.jsonl").exists() or not log.exists():
        return None
    lines = [x for x in log.read_text().splitlines() if x.strip()]
    return lines[-1].strip() if lines else "no metrics"


def _med(xs: list) -> float | None:
    xs = [x for x in xs if x is not None]
    return statistics.median(xs) if xs else None


def group_stats(run_dirs: Sequence[Path]) -> dict | None:
    """Medians over the runs of one (task, mode); None when none has metrics."""
    stats = [s for s in (run_stats(d) for d in run_dirs) if s is not None]
    if not stats:
        return None
    n_agents = len(stats[0]["rm_states"])
    return {
        "runs": len(stats), "finished": sum(s["finished"] for s in stats),
        "solved": sum(s["first_step"] is not None for s in stats),
        "first_step": _med([s["first_step"] for s in stats]),
        "first_wall": _med([s["first_wall"] for s in stats]),
        "first_team_steps": _med([s["first_team_steps"] for s in stats]),
        "held": sum(s["held_step"] is not None for s in stats),
        "held_step": _med([s["held_step"] for s in stats]),
        "held_wall": _med([s["held_wall"] for s in stats]),
        "final_success": statistics.mean(s["final_success"] for s in stats),
        "final_steps": _med([s["final_steps"] for s in stats]),
        "rm_states": [_med([s["rm_states"][i] for s in stats]) for i in range(n_agents)],
        "inducer_calls": _med([s["inducer_calls"] for s in stats]),
        "inducer_s": _med([s["inducer_s"] for s in stats]),
        "steps_per_s": _med([s["steps_per_s"] for s in stats]),
        "wall_s": sum(s["wall_s"] or 0.0 for s in stats),
    }


def fmt(x: float | None, spec: str, unit: str = "") -> str:
    return "-" if x is None else format(x, spec) + unit


def states(xs: list[float | None]) -> str:
    return "/".join(fmt(x, "g") for x in xs)
