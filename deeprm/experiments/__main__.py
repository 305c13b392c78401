"""``python -m deeprm.experiments {paper,scale} ...``: run a sweep, draw its figures/tables.

Exit status: 0 when the sweep's runs finished (some may have failed: each has its line), 2 on
bad arguments or when every run of the sweep failed (after its figures and tables are
written), with one ``error:`` line on stderr.
"""

from __future__ import annotations

import argparse
import sys

from deeprm.experiments import paper, runner, scale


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
    grids = len(runner.GRIDS)
    try:
        code = args.func(args)
    except (ValueError, RuntimeError) as err:
        print(f"python -m deeprm.experiments: error: {err}", file=sys.stderr)
        return 2
    for results in runner.GRIDS[grids:]:
        if code == 0 and results and all(r.status == "failed" for r in results):
            n = len(results)
            print(f"python -m deeprm.experiments: error: every run failed ({n} of {n}): "
                  "each run's line above says why", file=sys.stderr)
            code = 2
    return code


if __name__ == "__main__":
    sys.exit(main())
