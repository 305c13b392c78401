"""The paper's learning-curve figures and RM drawings, from run directories.

A figure has two panels against training steps (env transitions per agent): the greedy
team's steps to reach the goal (``team_steps``, capped at ``eval_max_steps`` when it fails)
and the average team reward, i.e. the fraction of evaluation episodes that reach the goal
(the team reward is 1 at the goal, 0 otherwise; undiscounted). Curves are the mean over
seeds with a 95% Student-t confidence band (drawn clipped to the possible range); the BFS
optimum is a dotted line. Runs of one mode are aligned on the evaluation steps all have.
"""

from __future__ import annotations

import math
import shutil
import subprocess
from collections import deque
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from deeprm.experiments.report import read_jsonl

if TYPE_CHECKING:
    from deeprm.rm import RewardMachine

COLOURS = {"provided": "#2ca02c", "learnt": "#e7298a", "none": "#e6ab02", "global": "grey"}
LABELS = {"provided": "provided RMs", "learnt": "learnt RMs", "none": "no RMs",
          "global": "global RM, projected"}


def t_quantile(p: float, df: int) -> float:
    """The ``p`` quantile of Student's t with ``df`` degrees of freedom (p >= 0.5)."""
    if not 0.5 <= p < 1 or df < 1:
        raise ValueError("need 0.5 <= p < 1 and df >= 1")
    c = math.exp(math.lgamma((df + 1) / 2) - math.lgamma(df / 2)) / math.sqrt(df * math.pi)

    def cdf(x: float) -> float:  # Simpson's rule on the density over [0, x]
        t = np.linspace(0.0, x, 4001)
        f = c * (1 + t * t / df) ** (-(df + 1) / 2)
        return 0.5 + (x / 12000) * (f[0] + f[-1] + 4 * f[1:-1:2].sum() + 2 * f[2:-1:2].sum())

    lo, hi = 0.0, 1.0
    while cdf(hi) < p:
        hi *= 2
    for _ in range(60):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if cdf(mid) < p else (lo, mid)
    return (lo + hi) / 2


def mean_ci(values: np.ndarray, level: float = 0.95) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean over axis 0 (seeds) and the Student-t confidence band ``(mean, low, high)``."""
    values = np.asarray(values, dtype=float)
    mean = values.mean(axis=0)
    n = values.shape[0]
    if n < 2:
        return mean, mean.copy(), mean.copy()
    half = t_quantile(0.5 + level / 2, n - 1) * values.std(axis=0, ddof=1) / math.sqrt(n)
    return mean, mean - half, mean + half


def load_curves(run_dirs: Sequence[Path]) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """``(steps, team_steps[seed, t], reward[seed, t])`` on the evaluation steps all runs
    have (unfinished runs shorten the curve); None without any metrics."""
    tables = [read_jsonl(Path(d) / "metrics.jsonl") for d in run_dirs]
    tables = [t for t in tables if t]
    if not tables:
        return None
    common = sorted(set.intersection(*({r["step"] for r in t} for t in tables)))
    by_step = [{r["step"]: r for r in t} for t in tables]
    steps = np.array(common, dtype=float)
    team = np.array([[b[s]["team_steps"] for s in common] for b in by_step], dtype=float)
    reward = np.array([[b[s]["team_success"] for s in common] for b in by_step], dtype=float)
    return steps, team, reward


def plot_task(curves: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]], title: str,
              path: Path, optimum: float | None = None, pdf: bool = True) -> dict:
    """Draw the two panels for ``{mode: load_curves(...)}``; returns the plotted numbers."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_steps, ax_rew) = plt.subplots(1, 2, figsize=(11, 4))
    drawn = {}
    for mode, (steps, team, reward) in curves.items():
        colour, style = COLOURS.get(mode, "black"), "--" if mode == "global" else "-"
        drawn[mode] = {}
        for ax, values, key, top in ((ax_steps, team, "team_steps", np.inf),
                                     (ax_rew, reward, "reward", 1.0)):
            mean, lo, hi = mean_ci(values)
            drawn[mode][key] = (mean, lo, hi)
            ax.plot(steps, mean, style, color=colour,
                    label=f"{LABELS.get(mode, mode)} (n={len(values)})")
            ax.fill_between(steps, np.clip(lo, 0, top), np.clip(hi, 0, top), color=colour,
                            alpha=0.2, linewidth=0)
    if optimum is not None:
        ax_steps.axhline(optimum, color="black", linestyle=":", label=f"optimum ({optimum})")
    ax_steps.set_ylabel("steps to reach the goal")
    ax_rew.set_ylabel("average team reward")
    ax_rew.set_ylim(-0.05, 1.05)
    for ax in (ax_steps, ax_rew):
        ax.set_xlabel("training steps (per agent)")
        ax.grid(alpha=0.3)
    ax_steps.legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    if pdf:
        fig.savefig(path.with_suffix(".pdf"))
    plt.close(fig)
    return drawn


def layers(rm: RewardMachine) -> dict[str, tuple[int, int]]:
    """``state -> (BFS depth from u0, position in its layer)``; unreachable states last."""
    depth, queue = {rm.u0: 0}, deque([rm.u0])
    while queue:
        u = queue.popleft()
        for e in rm.outgoing(u):
            if e.dst not in depth:
                depth[e.dst] = depth[u] + 1
                queue.append(e.dst)
    deepest = max(depth.values())
    for u in rm.states:
        depth.setdefault(u, deepest + 1)
    count: dict[int, int] = {}
    pos = {}
    for u in rm.states:
        pos[u] = (depth[u], count.get(depth[u], 0))
        count[depth[u]] = pos[u][1] + 1
    return pos


def draw_rm(rm: RewardMachine, path: Path, title: str) -> None:
    """The RM with matplotlib: layers by BFS depth, uA a double circle, formulas on edges."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle, FancyArrowPatch

    pos = {u: (2.2 * d, -1.6 * k) for u, (d, k) in layers(rm).items()}
    fig, ax = plt.subplots(figsize=(2.2 + 1.6 * len({d for d, _ in layers(rm).values()}),
                                    2.5 + 0.9 * max(-y for _, y in pos.values())))
    r = 0.35
    for u, (x, y) in pos.items():
        ax.add_patch(Circle((x, y), r, fill=False, lw=1.2))
        if u == rm.uA:
            ax.add_patch(Circle((x, y), r * 0.8, fill=False, lw=1.2))
        ax.text(x, y, u, ha="center", va="center", fontsize=9)
    x0, y0 = pos[rm.u0]
    ax.annotate("", (x0 - r, y0), (x0 - r - 0.6, y0), arrowprops={"arrowstyle": "->"})
    grouped: dict[tuple[str, str], list[str]] = {}
    for e in rm.edges:
        text = " ∧ ".join("¬" + lit[1:] if lit.startswith("!") else lit for lit in e.formula)
        grouped.setdefault((e.src, e.dst), []).append(text)
    for (src, dst), texts in grouped.items():
        (xa, ya), (xb, yb) = pos[src], pos[dst]
        back = (xb, -yb) < (xa, -ya)
        rad = 0.35 if back or (dst, src) in grouped else 0.0
        ax.add_patch(FancyArrowPatch((xa, ya), (xb, yb), connectionstyle=f"arc3,rad={rad}",
                                     arrowstyle="-|>", mutation_scale=12, shrinkA=14,
                                     shrinkB=14, lw=1.0))
        dx, dy = xb - xa, yb - ya
        mx, my = (xa + xb) / 2 + rad * dy / 2, (ya + yb) / 2 - rad * dx / 2
        ax.text(mx, my, "\n".join(texts), ha="center", va="center", fontsize=7,
                color="darkblue", bbox={"fc": "white", "ec": "none", "alpha": 0.8, "pad": 1})
    xs, ys = [p[0] for p in pos.values()], [p[1] for p in pos.values()]
    ax.set_xlim(min(xs) - 1.2, max(xs) + 0.8)
    ax.set_ylim(min(ys) - 1.0, max(ys) + 1.0)
    ax.set_aspect("equal")
    ax.axis("off")
    ax.set_title(title, fontsize=10)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(fig)


def final_rm_path(run_dir: Path, agent: int) -> Path | None:
    """The JSON of the last RM agent ``agent`` (1-indexed) used in the run."""
    folder = run_dir / "rms" / f"agent{agent}"
    files = list(folder.glob("rm*-step*.json")) if folder.is_dir() else []
    if not files:
        return None
    return max(files, key=lambda p: int(p.stem[2:].split("-")[0]))


def write_rm_pair(learnt: Path | None, paper_rm: RewardMachine, stem: str, folder: Path
                  ) -> list[Path]:
    """DOT (and PNG: Graphviz if installed, else matplotlib) of one agent's learnt final RM
    and of the paper's RM, as ``{stem}-learnt.*`` and ``{stem}-paper.*``."""
    from deeprm.rm import load, to_dot

    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for kind, rm in (("learnt", load(learnt) if learnt else None), ("paper", paper_rm)):
        if rm is None:
            continue
        dot = folder / f"{stem}-{kind}.dot"
        dot.write_text(to_dot(rm, name=f"{stem}_{kind}".replace("-", "_")))
        png = dot.with_suffix(".png")
        if shutil.which("dot"):
            subprocess.run(["dot", "-Tpng", str(dot), "-o", str(png)], check=True)
        else:
            draw_rm(rm, png, f"{stem}: {kind} ({rm.n_states} states)")
        written += [dot, png]
    return written
