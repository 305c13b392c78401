"""The Induction benchmark's figure: where LearnRM's time goes, state count by state count.

    python benchmarks/induction_plot.py RUNS.json [RUNS.json ...] --out FILE.png

``RUNS.json``: what ``benchmarks/induction.py --json FILE`` writes (``--plot FILE`` there
draws the same figure at once). Left: the seconds of each state count tried (log scale),
one line per case, coloured by the truth's size; o: refuted (no RM with that many states),
filled dot: the RM learnt, x: out of time. Right: the seconds so far against the state
count, each size's goal (``GOALS``, the issue's: a case's whole LearnRM call) dashed.

The JSON (one object): ``{"budget": S, "cases": [{"name", "truth_states", "status",
"learnt_states" (null without an RM), "seconds", "calls": [{"states", "sat" (true, false,
or null: out of time), "seconds", "mark"}]}]}``; ``mark`` as the table's (``d``, ``h``,
``p``, ``*``, ``(t)``).
"""

from __future__ import annotations

import argparse
import io
import json
import sys
from pathlib import Path

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from deeprm.training.rundir import write_atomic

GOALS = {10: 60.0, 12: 120.0}  # seconds for a whole case: random RMs of 10 and 12 states
FLOOR = 1e-4  # seconds: the figure's least (log scale); faster counts are drawn there
MARKERS = {False: ("o", "none"), True: ("o", "full"), None: ("x", "full")}


def load(paths: list[Path]) -> list[dict]:
    """The cases of one or more ``--json`` files, in order; a file that is not such JSON
    fails with its name and what is wrong."""
    cases = []
    for path in paths:
        try:
            data = json.loads(Path(path).read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise ValueError(f"{path}: cannot be read as JSON ({exc})") from None
        found = data.get("cases") if isinstance(data, dict) else None
        if not isinstance(found, list):
            raise ValueError(f"{path}: not a benchmarks/induction.py --json file (no "
                             f"list of cases)")
        for i, case in enumerate(found):
            missing = ({"name", "truth_states", "calls"} - set(case)
                       or set().union(*({"states", "sat", "seconds"} - set(c)
                                        for c in case["calls"])))
            if missing:
                raise ValueError(f"{path}: case {i + 1} lacks {', '.join(sorted(missing))}")
        cases += found
    return cases


def figure(cases: list[dict], title: str = "") -> Figure:
    """The two panels (module docstring) for ``cases`` (``load``'s dicts)."""
    sizes = sorted({c["truth_states"] for c in cases})
    colour = {n: f"C{i % 10}" for i, n in enumerate(sizes)}
    fig = Figure(figsize=(11, 4.5), layout="constrained")
    FigureCanvasAgg(fig)
    per, total = fig.subplots(1, 2)
    for case in cases:
        calls = case["calls"]
        xs = [c["states"] for c in calls]
        ys = [max(c["seconds"], FLOOR) for c in calls]
        so_far = [sum(c["seconds"] for c in calls[: i + 1]) for i in range(len(calls))]
        col = colour[case["truth_states"]]
        for ax, y in ((per, ys), (total, [max(s, FLOOR) for s in so_far])):
            ax.plot(xs, y, color=col, alpha=0.6, linewidth=1, gid=case["name"])
            for x, yy, call in zip(xs, y, calls, strict=True):
                marker, fill = MARKERS[call["sat"]]
                ax.plot([x], [yy], marker=marker, fillstyle=fill, color=col, markersize=5)
    for n in sizes:
        per.plot([], [], color=colour[n], label=f"truth: {n} states")
        if n in GOALS:
            total.axhline(GOALS[n], color=colour[n], linestyle="--", linewidth=1,
                          label=f"goal for {n} states: {GOALS[n]:g} s")
    for ax, what in ((per, "seconds at this state count"), (total, "seconds so far")):
        ax.set_yscale("log")
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.set_xlabel("state count tried (u0 .. uA)")
        ax.set_ylabel(what)
        ax.grid(True, which="major", alpha=0.3)
    per.plot([], [], "o", fillstyle="none", color="grey", label="refuted")
    per.plot([], [], "o", color="grey", label="RM learnt")
    per.plot([], [], "x", color="grey", label="out of time")
    per.legend(fontsize=8, loc="upper left")
    if any(n in GOALS for n in sizes):
        total.legend(fontsize=8, loc="upper left")
    if title:
        fig.suptitle(title)
    return fig


def plot(cases: list[dict], out: Path, title: str = "") -> None:
    """Write :func:`figure` as a PNG (``rundir.write_atomic``: no half-written file)."""
    png = io.BytesIO()
    figure(cases, title).savefig(png, format="png", dpi=110)
    write_atomic(Path(out), png.getvalue())


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", nargs="+", type=Path, help="benchmarks/induction.py --json files")
    ap.add_argument("--out", type=Path, required=True, help="the PNG to write")
    ap.add_argument("--title", default="", help="the figure's title")
    args = ap.parse_args(argv)
    if not args.out.resolve().parent.is_dir():
        sys.exit(f"error: {args.out}: its folder does not exist")
    try:
        cases = load(args.runs)
    except ValueError as exc:
        sys.exit(f"error: {exc}")
    if not cases:
        sys.exit(f"error: no cases in {' '.join(map(str, args.runs))}")
    plot(cases, args.out, args.title)
    print(f"wrote {args.out} ({len(cases)} cases)")


if __name__ == "__main__":
    main()
