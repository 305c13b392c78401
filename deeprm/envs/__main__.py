"""``python -m deeprm.envs``: look at maps, ask the oracle, play scripted episodes.

    python -m deeprm.envs list
    python -m deeprm.envs show MAP
    python -m deeprm.envs optimal MAP [--method auto|bfs|structured]
    python -m deeprm.envs play MAP --actions FILE [--no-slip] [--json] [--isolated I] [--seed S]
                               [--labelling gated|physical]

MAP is a named map (``list`` shows them), a generated map name (``three-buttons-25``,
``rendezvous-25x4``) or a ``.map`` file. ``--isolated I`` plays agent A_I (1-indexed) alone
with its simulated teammates; its actions file then has one action a line. ``--labelling``
picks the labelling function: ``gated`` (default, the original code's: events only at their
stage of the task) or ``physical`` (the seed paper's implementation: events on every
physical change).
"""

from __future__ import annotations

import argparse
import json
import sys

from deeprm.envs.dynamics import LABELLINGS
from deeprm.envs.layout import GridMap
from deeprm.envs.named import get_map, map_names
from deeprm.envs.oracle import Unsolvable, optimal_steps
from deeprm.envs.play import load_actions, play
from deeprm.envs.render import draw_map


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m deeprm.envs", description=__doc__.split("\n")[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    sub.add_parser("list", help="list the named maps")
    show = sub.add_parser("show", help="draw a map")
    show.add_argument("map")
    opt = sub.add_parser("optimal", help="fewest team steps to the goal, without slips")
    opt.add_argument("map")
    opt.add_argument("--method", default="auto", choices=("auto", "bfs", "structured"))
    pl = sub.add_parser("play", help="run a scripted joint-action sequence")
    pl.add_argument("map")
    pl.add_argument("--actions", required=True, help="file: one line a step, an action per agent")
    pl.add_argument("--no-slip", action="store_true", help="moves always go as intended")
    pl.add_argument("--json", action="store_true", help="one JSON object a step")
    pl.add_argument("--isolated", type=int, metavar="I", help="play agent A_I alone (1-indexed)")
    pl.add_argument("--seed", type=int, default=0)
    pl.add_argument("--labelling", default="gated", choices=LABELLINGS,
                    help="gated: events at their task stage (original); physical: on every "
                         "physical change (the seed paper's implementation)")
    return p


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        if args.cmd == "list":
            print("\n".join(map_names()))
            return 0
        m = get_map(args.map)
        if args.cmd == "show":
            print(draw_map(m))
        elif args.cmd == "optimal":
            print(optimal_steps(m, args.method))
        else:
            return _play(m, args)
    except (ValueError, Unsolvable) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0


def _play(m: GridMap, args: argparse.Namespace) -> int:
    agent = None
    if args.isolated is not None:
        if not 1 <= args.isolated <= m.n_agents:
            raise ValueError(
                f"--isolated {args.isolated}: map {m.name!r} has agents A1..A{m.n_agents}"
            )
        agent = args.isolated - 1
    actions = load_actions(args.actions, 1 if agent is not None else m.n_agents)
    steps = play(m, actions, isolated=agent, slip=0.0 if args.no_slip else 0.02, seed=args.seed,
                 labelling=args.labelling)
    for s in steps:
        if args.json:
            print(json.dumps({"t": s.t, "positions": s.positions, "label": s.label}))
        else:
            pos = " ".join(f"A{i + 1 if agent is None else agent + 1}=({r},{c})"
                           for i, (r, c) in enumerate(s.positions))
            print(f"t={s.t:<4d} {pos}  {'{' + ', '.join(s.label) + '}'}")
    last = steps[-1]
    what = "team task" if agent is None else f"A{agent + 1}'s sub-task"
    status = f"{what} done at step {last.t}" if last.done else f"{what} not done"
    print(status, file=sys.stderr if args.json else sys.stdout)
    return 0


if __name__ == "__main__":
    sys.exit(main())
