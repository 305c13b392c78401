"""``python -m deeprm.experiments {paper,scale} ...``: run a sweep, draw its figures/tables."""

from __future__ import annotations

import argparse
import sys

from deeprm.experiments import paper, scale


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="python -m deeprm.experiments",
        description="Experiment sweeps over independent, resumable training runs "
                    "(local processes or Ray).")
    sub = ap.add_subparsers(dest="command", required=True, metavar="{paper,scale}")
    paper.add_parser(sub)
    scale.add_parser(sub)
    return ap


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, RuntimeError) as err:
        print(f"python -m deeprm.experiments: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
