"""Command line for RM files: ``python -m deeprm.rm {show,project,equiv} ...``.

Exit status: 0 on success (``equiv``: equivalent), 1 when ``equiv`` finds the RMs differ,
2 on bad input (one ``error:`` line on stderr, no traceback). An RM that loads but is most
likely not what was meant (its final state unreachable) gets a ``warning:`` line on stderr.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from collections.abc import Sequence

from deeprm.rm.dot import to_dot
from deeprm.rm.equivalence import equivalent
from deeprm.rm.errors import RMError, RMWarning
from deeprm.rm.io import load
from deeprm.rm.io_json import to_json
from deeprm.rm.io_text import to_text
from deeprm.rm.machine import Label
from deeprm.rm.projection import project

EPILOG = """\
file formats (told from the content): JSON ({"propositions": ..., "edges": [...]}), the original
project's format (first line: the initial state number), or the text format:
  propositions: by bg a2br a2lr br
  states: u0 u1 u2 u3 uA
  initial: u0
  final: uA
  u3 -> u2 : a2lr & !br

examples:
  python -m deeprm.rm show deeprm/rm/data/three-buttons/global.json --dot | dot -Tpdf -o rm.pdf
  python -m deeprm.rm project deeprm/rm/data/three-buttons/global.json --props by,br,g
  python -m deeprm.rm equiv a.json b.rm --labels events
"""


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m deeprm.rm",
        description="Show, project and compare reward machines.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    show = sub.add_parser("show", help="print an RM (text format by default)")
    show.add_argument("file", help="RM file (JSON, text or original format)")
    fmt = show.add_mutually_exclusive_group()
    fmt.add_argument("--json", action="store_true", help="print JSON")
    fmt.add_argument("--dot", action="store_true", help="print Graphviz DOT")
    proj = sub.add_parser("project", help="project an RM onto some propositions")
    proj.add_argument("file", help="RM file of an event RM")
    proj.add_argument("--props", required=True, help="comma-separated local propositions")
    proj.add_argument("--json", action="store_true", help="print JSON instead of text")
    equiv = sub.add_parser("equiv", help="check two RMs for equivalence (exit 1 if not)")
    equiv.add_argument("a", help="first RM file")
    equiv.add_argument("b", help="second RM file")
    equiv.add_argument(
        "--labels",
        choices=("all", "events"),
        default="all",
        help="all labels, or only single events (default: all)",
    )
    return parser


def _format_trace(trace: list[Label]) -> str:
    return "[" + ", ".join("{" + ", ".join(sorted(label)) + "}" for label in trace) + "]"


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", RMWarning)
        code = _run(args)
    for warning in caught:
        if issubclass(warning.category, RMWarning):
            print(f"warning: {warning.message}", file=sys.stderr)
        else:  # not ours: as Python would have shown it
            warnings.showwarning(warning.message, warning.category, warning.filename,
                                 warning.lineno)
    return code


def _run(args: argparse.Namespace) -> int:
    try:
        if args.command == "show":
            rm = load(args.file)
            print(to_json(rm) if args.json else to_dot(rm) if args.dot else to_text(rm), end="")
        elif args.command == "project":
            props = [p.strip() for p in args.props.split(",") if p.strip()]
            rm = project(load(args.file), props)
            print(to_json(rm) if args.json else to_text(rm), end="")
        else:
            a, b = load(args.a), load(args.b)
            same, trace = equivalent(a, b, labels=args.labels)
            if same:
                print("equivalent")
                return 0
            assert trace is not None
            which = args.a if a.accepts(trace) else args.b
            print(f"not equivalent: {_format_trace(trace)} is a goal trace of {which} only")
            return 1
    except RMError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
