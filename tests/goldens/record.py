"""Re-record the golden ``metrics.jsonl`` files that ``tests/test_goldens.py`` compares
byte for byte, with the code of the checkout this script is in.

    python tests/goldens/record.py                        # every case in cases.json
    python tests/goldens/record.py --only rendezvous-learnt-tabular three-buttons-none-deep

When re-recording is legitimate: only when a change is *meant* to alter what training does
(a fixed learning bug, a new default, another use of the random streams, a new metrics
column), and the commit that carries the new goldens says so and why. Never to make
``test_goldens.py`` pass after a change meant to keep behaviour (a refactor, a speed-up, a
move of code): there a differing golden is the bug. Re-record only the cases the change is
meant to move (``--only``), and check the diff of the ``.jsonl`` files before committing.

Each case is ``python train.py ARGV --out TMP`` in a fresh interpreter, ``ARGV`` from
``cases.json`` (name, argv without ``--out``, and ``slow``: left out of the default pytest
run). ``PYTHONPATH`` puts this checkout's package first (checked, since the venv may hold
another checkout in editable mode). Every case is trained twice and written only if the two
files are the same bytes (``--once``: trust one run); the training seconds of each run
(``timing.jsonl``'s last ``wall_s``) are printed.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
CASES = HERE / "cases.json"


def load_cases() -> list[dict]:
    return json.loads(CASES.read_text())


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), *filter(None, [env.get("PYTHONPATH")])])
    return env


def check_import() -> None:
    """The fresh interpreters import this checkout's ``deeprm``, not another one's."""
    code = "import deeprm.training.run as m; print(m.__file__)"
    found = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=_env(), check=True,
                           capture_output=True, text=True).stdout.strip()
    if not Path(found).resolve().is_relative_to(ROOT):
        raise SystemExit(f"record.py: the subprocess imports {found}, not {ROOT}'s deeprm")


def run_case(argv: list[str], out: Path) -> tuple[bytes, float]:
    """``train.py ARGV --out OUT`` in a fresh interpreter: its metrics.jsonl bytes and its
    training seconds."""
    proc = subprocess.run([sys.executable, str(ROOT / "train.py"), *argv, "--out", str(out)],
                          cwd=ROOT, env=_env(), capture_output=True, text=True, timeout=900)
    if proc.returncode != 0:
        raise SystemExit(f"train.py {' '.join(argv)} failed ({proc.returncode}):\n"
                         f"{proc.stderr[-3000:]}")
    timing = (out / "timing.jsonl").read_text().splitlines()
    return (out / "metrics.jsonl").read_bytes(), json.loads(timing[-1])["wall_s"]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--only", nargs="+", metavar="CASE", help="re-record these cases only")
    p.add_argument("--once", action="store_true",
                   help="train each case once (default: twice, and the bytes must agree)")
    args = p.parse_args(argv)
    cases = load_cases()
    names = [c["name"] for c in cases]
    if args.only:
        unknown = sorted(set(args.only) - set(names))
        if unknown:
            p.error(f"unknown case(s) {', '.join(unknown)}; cases.json has {', '.join(names)}")
        cases = [c for c in cases if c["name"] in args.only]
    check_import()
    bad = []
    with tempfile.TemporaryDirectory(prefix="goldens-") as tmp:
        for case in cases:
            runs = [run_case(case["argv"], Path(tmp) / f"{case['name']}-{k}")
                    for k in range(1 if args.once else 2)]
            seconds = " / ".join(f"{s:.1f}" for _, s in runs)
            rows = runs[0][0].count(b"\n")
            if any(data != runs[0][0] for data, _ in runs):
                bad.append(case["name"])
                print(f"{case['name']}: NOT deterministic, not written (training {seconds} s)")
                continue
            (HERE / f"{case['name']}.jsonl").write_bytes(runs[0][0])
            print(f"{case['name']}: {rows} rows, training {seconds} s")
    if bad:
        print(f"record.py: differing runs, goldens left as they were: {', '.join(bad)}",
              file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
