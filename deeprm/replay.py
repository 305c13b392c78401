"""Play back a run's last evaluation episode without a viewer (matplotlib, Agg backend).

    python -m deeprm.replay RUN_DIR                      # RUN_DIR/replay.png: a strip of panels
    python -m deeprm.replay RUN_DIR --out ep.gif         # an animation, every step
    python -m deeprm.replay RUN_DIR --every 5            # every 5th step (the last one always)

Reads ``RUN_DIR/last_eval.json`` (written at every evaluation: the first greedy team episode)
and the task from ``RUN_DIR/config.json``. Each panel shows the map (walls dark, door tiles in
their colour, faded and hatched once open, buttons, goal(s), the rendezvous cell W), the agents
as numbered dots with a fading trail, and a title with t, the team label and each agent's RM
state. The strip has at most ``MAX_PANELS`` panels unless ``--every`` asks for more.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Rectangle

from deeprm.envs.layout import GridMap
from deeprm.envs.named import get_map
from deeprm.scene import (
    DOOR_RGB,
    RENDEZVOUS_RGB,
    WALL_RGB,
    agent_rgb,
    door_open,
)

MAX_PANELS = 12
COLUMNS = 4  # panels per row of a strip
PANEL_IN, TITLE_IN, DPI = 3.0, 0.6, 100  # a panel is PANEL_IN wide, PANEL_IN + TITLE_IN high
TRAIL = 6
FPS = 4


class ReplayError(Exception):
    """A problem with the run directory or the options: exit code 2."""


def _rgb(rgb: tuple[int, ...], alpha: float = 1.0) -> tuple[float, ...]:
    return (*(v / 255 for v in rgb[:3]), alpha)


def load_run(run_dir: Path) -> tuple[GridMap, dict[str, Any]]:
    """The map and the ``last_eval.json`` episode of a run directory. Whatever the file
    holds, a problem is one ReplayError naming the file: the episode returned has every
    field the panels read (positions on the map, an RM state of each agent's RM per step,
    labels and flags where given), of the right types and lengths."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise ReplayError(f"no such run directory: {run_dir}")
    path = run_dir / "last_eval.json"
    if not path.is_file():
        raise ReplayError(f"{path} not found (the run has not been evaluated yet?)")

    def read(file: Path) -> Any:
        try:
            return json.loads(file.read_bytes().decode("utf-8"))  # JSON: \r is whitespace
        except OSError as err:
            raise ReplayError(f"{file}: cannot read: {err.strerror or err}") from None
        except UnicodeDecodeError as err:
            raise ReplayError(f"{file}: not UTF-8 text (byte {err.object[err.start]:#04x} at "
                              f"offset {err.start})") from None
        except json.JSONDecodeError as err:
            raise ReplayError(f"{file}: invalid JSON ({err})") from None
        except RecursionError:
            raise ReplayError(f"{file}: invalid JSON (nested too deeply)") from None
        except ValueError as err:  # an integer past int()'s digit limit
            raise ReplayError(f"{file}: invalid JSON ({err})") from None

    def bad(what: str) -> ReplayError:
        return ReplayError(f"{path}: {what}")

    def ints(value: Any) -> bool:
        return isinstance(value, list) and all(
            isinstance(v, int) and not isinstance(v, bool) for v in value)

    def strings(value: Any) -> bool:
        return isinstance(value, list) and all(isinstance(v, str) for v in value)

    episode = read(path)
    if not isinstance(episode, dict):
        raise bad("expected a JSON object (an episode)")
    if not episode.get("positions"):
        raise bad("no recorded positions")
    task = episode.get("task")
    config = run_dir / "config.json"
    if config.is_file():
        saved = read(config)
        task = saved.get("task", task) if isinstance(saved, dict) else task
    if task is None:
        raise bad(f"names no task, and there is no {config}")
    if not isinstance(task, str):
        raise bad(f"the task must be a map name, got {type(task).__name__}")
    try:
        m = get_map(task)
    except ValueError as err:
        raise bad(f"task {task[:80]!r}: {err}") from None
    positions, rms = episode["positions"], episode.get("rms")
    if not isinstance(positions, list) or not all(
            isinstance(row, list) and len(row) == m.n_agents
            and all(ints(p) and len(p) == 2 and 0 <= p[0] < m.height and 0 <= p[1] < m.width
                    for p in row) for row in positions):
        raise bad(f"positions must be a list of steps, each a [row, col] on the "
                  f"{m.height}x{m.width} map {task!r} for each of its {m.n_agents} agents")
    if not isinstance(rms, list) or not all(
            isinstance(rm, dict) and strings(rm.get("states")) and rm["states"] for rm in rms):
        raise bad("rms must be a list of RMs, each with its list of state names")
    states = episode.get("rm_states")
    if not isinstance(states, list) or len(states) < len(positions) or not all(
            ints(row) and len(row) == len(rms)
            and all(0 <= u < len(rm["states"]) for u, rm in zip(row, rms, strict=True))
            for row in states):
        raise bad(f"rm_states must hold, for each of the {len(positions)} steps, a state "
                  f"index of each of the {len(rms)} RMs")
    labels, flags, names = (episode.get(k) for k in ("labels", "flags", "flag_names"))
    if labels is not None and not (isinstance(labels, list) and all(map(strings, labels))):
        raise bad("labels must be a list of steps, each a list of proposition names")
    if names is not None and not strings(names):
        raise bad("flag_names must be a list of names")
    if flags is not None and not (isinstance(flags, list) and all(
            isinstance(row, list) and len(row) >= len(names or ())
            and all(isinstance(f, (bool, int, float)) for f in row) for row in flags)):
        raise bad("flags must be a list of steps, each a value per flag name")
    for key in ("step", "steps"):
        if not isinstance(episode.get(key, 0), (int, float, type(None))):
            raise bad(f"{key} must be a number of steps")
    if not isinstance(episode.get("success", False), (bool, int, float, type(None))):
        raise bad("success must be true or false")
    return m, episode


def frames(n_steps: int, every: int | None = None) -> list[int]:
    """Every ``every``-th t of ``0..n_steps`` and ``n_steps`` itself; by default ``every`` is
    chosen so that there are at most ``MAX_PANELS``."""
    if every is None:
        every = max(1, math.ceil(n_steps / (MAX_PANELS - 1)))
    if every < 1:
        raise ReplayError(f"--every must be >= 1, got {every}")
    ts = list(range(0, n_steps, every))
    return [*ts, n_steps]


def grid_shape(n_panels: int) -> tuple[int, int]:
    """(rows, columns) of a strip of ``n_panels``."""
    cols = min(COLUMNS, n_panels)
    return math.ceil(n_panels / cols), cols


def title(episode: dict[str, Any], t: int) -> str:
    labels = episode.get("labels") or []
    label = ", ".join(labels[t]) if t < len(labels) else ""
    states = [rm["states"][u] for rm, u in zip(episode["rms"], episode["rm_states"][t],
                                                strict=True)]
    rm_line = " ".join(f"A{i + 1}:{s}" for i, s in enumerate(states))
    return f"t={t}  {{{label}}}\n{rm_line}"


def draw_frame(ax: Axes, m: GridMap, episode: dict[str, Any], t: int) -> None:
    """Panel ``t`` of the episode on ``ax``."""
    ax.clear()
    ax.set_xlim(0, m.width)
    ax.set_ylim(m.height, 0)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    ax.add_patch(Rectangle((0, 0), m.width, m.height, facecolor="#f5f5f0", edgecolor="none"))
    for r, c in m.walls:
        ax.add_patch(Rectangle((c, r), 1, 1, facecolor=_rgb(WALL_RGB), edgecolor="none"))
    for colour, tiles in m.doors.items():
        rgb, is_open = DOOR_RGB.get(colour, (0, 0, 0)), door_open(episode, colour, t)
        for r, c in tiles:
            ax.add_patch(Rectangle((c, r), 1, 1, facecolor=_rgb(rgb, 0.2 if is_open else 0.9),
                                   edgecolor=_rgb(rgb, 0.6), hatch="//" if is_open else None,
                                   linewidth=0.5))
    for colour, (r, c) in m.buttons.items():
        ax.add_patch(Rectangle((c + 0.15, r + 0.15), 0.7, 0.7, facecolor=_rgb(
            DOOR_RGB.get(colour, (0, 0, 0))), edgecolor="black", linewidth=1.0))
    if m.goal is not None:
        ax.text(m.goal[1] + 0.5, m.goal[0] + 0.5, "G", ha="center", va="center",
                fontsize=11, fontweight="bold")
    for i, (r, c) in enumerate(m.goals):
        ax.text(c + 0.5, r + 0.5, f"G{i + 1}", ha="center", va="center", fontsize=7,
                color=_rgb(agent_rgb(i)), fontweight="bold")
    if m.rendezvous is not None:
        r, c = m.rendezvous
        ax.add_patch(Rectangle((c, r), 1, 1, facecolor=_rgb(RENDEZVOUS_RGB, 0.35),
                               edgecolor=_rgb(RENDEZVOUS_RGB), linewidth=1.0))
        ax.text(c + 0.5, r + 0.5, "W", ha="center", va="center", fontsize=9,
                color=_rgb(RENDEZVOUS_RGB), fontweight="bold")
    positions = episode["positions"]
    n = len(positions[t])
    for i in range(n):
        path = [positions[k][i] for k in range(max(0, t - TRAIL), t + 1)]
        for k in range(1, len(path)):
            (r0, c0), (r1, c1) = path[k - 1], path[k]
            ax.plot([c0 + 0.5, c1 + 0.5], [r0 + 0.5, r1 + 0.5], color=_rgb(agent_rgb(i)),
                    alpha=0.15 + 0.6 * k / len(path), linewidth=2.5, solid_capstyle="round")
    here: dict[tuple[int, int], list[int]] = {}
    for i, (r, c) in enumerate(positions[t]):
        here.setdefault((r, c), []).append(i)
    for (r, c), ids in here.items():
        k = len(ids)
        for j, i in enumerate(ids):  # agents sharing a cell side by side
            x, y = c + 0.5 + 0.8 / k * (j - (k - 1) / 2), r + 0.5
            ax.add_patch(Circle((x, y), min(0.36, 0.4 / k), facecolor=_rgb(agent_rgb(i)),
                                edgecolor="black", lw=0.8))
            ax.text(x, y, str(i + 1), ha="center", va="center", color="white",
                    fontsize=8 if k == 1 else 6, fontweight="bold")
    ax.set_title(title(episode, t), fontsize=8)


def _figure(rows: int, cols: int) -> tuple[Figure, list[Axes]]:
    """A figure on the Agg canvas (no pyplot: no global backend or figure state)."""
    fig = Figure(figsize=(cols * PANEL_IN, rows * (PANEL_IN + TITLE_IN)), dpi=DPI)
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, cols, squeeze=False)
    fig.subplots_adjust(left=0.02, right=0.98, bottom=0.02, top=1 - 0.2 / rows,
                        wspace=0.08, hspace=TITLE_IN / PANEL_IN + 0.05)
    return fig, list(axes.flat)


def _suptitle(fig: Figure, episode: dict[str, Any], short: bool = False) -> None:
    outcome = "success" if episode.get("success") else "no success"
    if short:  # one panel wide
        fig.suptitle(f"{episode.get('task')}, step {episode.get('step')}: {outcome}", fontsize=8)
        return
    fig.suptitle(f"{episode.get('task')}: evaluation at step {episode.get('step')}, {outcome} "
                 f"({episode.get('steps')} steps)", fontsize=10)


def render_strip(m: GridMap, episode: dict[str, Any], out: Path,
                 every: int | None = None) -> list[int]:
    """A PNG of panels (``grid_shape``) for ``frames(T, every)``; returns the t's drawn."""
    ts = frames(len(episode["positions"]) - 1, every)
    rows, cols = grid_shape(len(ts))
    fig, axes = _figure(rows, cols)
    for ax, t in zip(axes, ts, strict=False):
        draw_frame(ax, m, episode, t)
    for ax in axes[len(ts):]:
        ax.axis("off")
    _suptitle(fig, episode, short=len(ts) == 1)
    fig.savefig(out, dpi=DPI)
    return ts


def render_gif(m: GridMap, episode: dict[str, Any], out: Path,
               every: int | None = None) -> list[int]:
    """An animated GIF, one frame per t of ``frames(T, every or 1)``; returns the t's."""
    try:
        import PIL  # noqa: F401
    except ImportError:
        raise ReplayError("writing a GIF needs pillow (pip install pillow); "
                          "write a .png strip instead") from None
    from matplotlib.animation import FuncAnimation, PillowWriter

    ts = frames(len(episode["positions"]) - 1, every or 1)
    fig, (ax,) = _figure(1, 1)
    _suptitle(fig, episode, short=True)
    anim = FuncAnimation(fig, lambda t: draw_frame(ax, m, episode, t), frames=ts,
                         repeat=False)
    anim.save(out, writer=PillowWriter(fps=FPS), dpi=DPI)
    return ts


def replay(run_dir: Path, out: Path | None = None, every: int | None = None) -> Path:
    """Render ``run_dir``'s last evaluation episode to ``out`` (.png or .gif)."""
    out = Path(out) if out is not None else Path(run_dir) / "replay.png"
    if out.suffix.lower() not in (".png", ".gif"):
        raise ReplayError(f"--out must end in .png or .gif, got {out}")
    m, episode = load_run(Path(run_dir))
    render = render_gif if out.suffix.lower() == ".gif" else render_strip
    render(m, episode, out, every)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m deeprm.replay",
                                     description=__doc__.split("\n")[0])
    parser.add_argument("run_dir", type=Path, help="a train.py run directory")
    parser.add_argument("--out", type=Path, default=None,
                        help="FILE.png (a strip of panels) or FILE.gif (default: "
                             "RUN_DIR/replay.png)")
    parser.add_argument("--every", type=int, default=None,
                        help="draw every K-th step (default: PNG at most 12 panels, GIF all)")
    args = parser.parse_args(argv)
    try:
        out = replay(args.run_dir, args.out, args.every)
    except ReplayError as err:
        print(f"replay: error: {err}", file=sys.stderr)
        return 2
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
