"""Golden metrics: short training runs write ``metrics.jsonl`` byte for byte as recorded.

``tests/goldens/cases.json`` names each case and its train.py argv (without ``--out``);
``tests/goldens/<case>.jsonl`` is the file that argv wrote when recorded. Both paper tasks x
``--rm learnt|provided|none`` x ``--agent deep|tabular``, a few seconds of training each.
``metrics.jsonl`` is deterministic (same seed, same file), so any change of behaviour, in
learning, RM induction, evaluation or the rows' format, shows here. A change meant to keep
behaviour (a refactor) must leave every golden as it is; one meant to change it re-records
the cases it moves with ``python tests/goldens/record.py --only CASE...`` and says so in its
commit (see that script's docstring).

The runs are in this process (``main(parse(argv))``, as ``test_train.py``'s determinism
check), sparing a fresh interpreter's seconds of imports. Cases with ``"slow": true`` run
with ``-m slow``; the default run keeps the quickest few, between them deep and tabular,
learnt and provided/none RMs, and both tasks.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.train_cli import train_here

GOLDENS = Path(__file__).resolve().parent / "goldens"
CASES = json.loads((GOLDENS / "cases.json").read_text())


def _param(case: dict) -> object:
    marks = [pytest.mark.slow] if case["slow"] else []
    return pytest.param(case, id=case["name"], marks=marks)


def first_difference(got: bytes, want: bytes) -> str:
    """Where ``got`` first departs from the golden ``want``, in words: the row, its step,
    the columns that differ, and both lines."""
    new, old = got.decode().splitlines(), want.decode().splitlines()
    for k, (a, b) in enumerate(zip(new, old, strict=False)):
        if a != b:
            try:
                ra, rb = json.loads(a), json.loads(b)
                cols = sorted(c for c in ra.keys() | rb.keys() if ra.get(c) != rb.get(c))
                what = f"row {k + 1} (golden step {rb.get('step')}) differs in {cols}"
            except (json.JSONDecodeError, AttributeError):
                what = f"row {k + 1} differs (not a JSON object)"
            return f"{what}:\n  golden: {b}\n  now:    {a}"
    if len(new) != len(old):
        return (f"{len(new)} rows, the golden has {len(old)}; the first "
                f"{min(len(new), len(old))} agree")
    return "the rows agree but the bytes do not (line ends or a final newline)"


@pytest.mark.parametrize("case", [_param(c) for c in CASES])
def test_metrics_match_the_golden(case, tmp_path):
    out = tmp_path / "run"
    assert train_here(*case["argv"], "--out", str(out)) == 0
    got, want = (out / "metrics.jsonl").read_bytes(), (GOLDENS / f"{case['name']}.jsonl")
    if got != want.read_bytes():
        pytest.fail(f"{case['name']}: metrics.jsonl is not the golden {want.name}: "
                    f"{first_difference(got, want.read_bytes())}\n(re-record only for a change "
                    f"meant to alter behaviour: tests/goldens/record.py --only {case['name']})",
                    pytrace=False)


def test_every_case_has_a_golden_and_every_golden_a_case():
    names = [c["name"] for c in CASES]
    assert len(names) == len(set(names))
    assert sorted(names) == sorted(p.stem for p in GOLDENS.glob("*.jsonl"))
    for case in CASES:
        assert "--out" not in case["argv"] and set(case) == {"name", "argv", "slow"}


def test_first_difference_names_the_row_and_the_columns():
    want = b'{"loss": 1.0, "step": 4}\n{"loss": 2.0, "step": 8}\n'
    assert first_difference(b'{"loss": 1.0, "step": 4}\n{"loss": 2.5, "step": 8}\n',
                            want).startswith("row 2 (golden step 8) differs in ['loss']")
    assert first_difference(want[:25], want).startswith("1 rows, the golden has 2")
