"""benchmarks/induction.py --json / --plot and benchmarks/induction_plot.py: the per-count
record of LearnRM's calls, and the figure drawn from it."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

import induction  # noqa: E402  (benchmarks/induction.py)
import induction_plot  # noqa: E402

PNG = b"\x89PNG\r\n\x1a\n"


def synthetic() -> list[dict]:
    def case(name, truth, calls):
        return {"name": name, "truth_states": truth, "status": "ok", "seconds": 0.0,
                "learnt_states": None,
                "calls": [{"states": n, "sat": sat, "seconds": s, "mark": ""}
                          for n, sat, s in calls]}

    return [case("a", 10, [(2, False, 1e-6), (3, False, 0.5), (4, True, 2.0)]),
            case("b", 12, [(2, False, 0.01), (3, None, 30.0)])]


def test_the_benchmark_records_every_count_and_draws_them(tmp_path):
    import torch

    out, png = tmp_path / "runs.json", tmp_path / "runs.png"
    threads = torch.get_num_threads()
    try:  # the benchmark sets torch to one thread: give the worker its own back after
        induction.main(["--cases", "rand-4-s0", "rand-6-s1", "--no-peer", "--repeat", "1",
                        "--json", str(out), "--plot", str(png)])
    finally:
        torch.set_num_threads(threads)
    data = json.loads(out.read_text())
    assert data["budget"] == 120.0
    assert [c["name"] for c in data["cases"]] == ["rand-4-s0", "rand-6-s1"]
    for case in data["cases"]:
        calls = case["calls"]
        assert [c["states"] for c in calls] == list(range(2, 2 + len(calls)))
        assert [c["sat"] for c in calls] == [False] * (len(calls) - 1) + [True]
        assert case["status"] == "ok" and case["learnt_states"] == calls[-1]["states"]
        assert case["truth_states"] == int(case["name"].split("-")[1])
        assert math.isclose(case["seconds"], sum(c["seconds"] for c in calls))
        assert calls[0]["mark"] == "d"  # two states: decided without clingo
    assert png.read_bytes()[:8] == PNG
    assert not list(tmp_path.glob("*.part"))


def test_the_figure_has_each_count_and_the_sum_so_far():
    fig = induction_plot.figure(synthetic())
    per, total = fig.axes
    for ax, want in ((per, {"a": [1e-4, 0.5, 2.0], "b": [0.01, 30.0]}),
                     (total, {"a": [1e-4, 0.5 + 1e-6, 2.5 + 1e-6], "b": [0.01, 30.01]})):
        lines = {ln.get_gid(): ln for ln in ax.get_lines() if ln.get_gid()}
        assert set(lines) == {"a", "b"}
        for name, ys in want.items():
            assert list(lines[name].get_xdata()) == list(range(2, 2 + len(ys)))
            assert lines[name].get_ydata() == pytest.approx(ys)  # the floor: 1e-4 s
    markers = [(ln.get_marker(), ln.get_fillstyle(), ln.get_ydata()[0])
               for ln in per.get_lines() if len(ln.get_xdata()) == 1]
    assert ("x", "full", 30.0) in markers  # out of time
    assert ("o", "full", 2.0) in markers and ("o", "none", 0.5) in markers
    goals = sorted(ln.get_ydata()[0] for ln in total.get_lines()
                   if ln.get_linestyle() == "--")
    assert goals == [60.0, 120.0]


def test_the_plot_script_reads_several_files(tmp_path):
    first, second = tmp_path / "10.json", tmp_path / "12.json"
    a, b = synthetic()
    first.write_text(json.dumps({"budget": 60, "cases": [a]}))
    second.write_text(json.dumps({"budget": 120, "cases": [b]}))
    png = tmp_path / "both.png"
    induction_plot.main([str(first), str(second), "--out", str(png)])
    assert png.read_bytes()[:8] == PNG
    assert [c["name"] for c in induction_plot.load([first, second])] == ["a", "b"]


@pytest.mark.parametrize("text, why", [
    ("{not json", "cannot be read as JSON"),
    ('{"rows": []}', "no list of cases"),
    ('{"cases": [{"name": "a", "truth_states": 4, "calls": [{"states": 2}]}]}',
     "case 1 lacks sat, seconds"),
])
def test_a_bad_file_fails_with_its_name_and_no_png(tmp_path, capsys, text, why):
    bad, png = tmp_path / "bad.json", tmp_path / "out.png"
    bad.write_text(text)
    with pytest.raises(SystemExit) as exc:
        induction_plot.main([str(bad), "--out", str(png)])
    assert str(bad) in str(exc.value) and why in str(exc.value)
    assert not png.exists()


def test_an_output_folder_that_does_not_exist_is_named(tmp_path):
    runs = tmp_path / "runs.json"
    runs.write_text(json.dumps({"cases": synthetic()}))
    missing = tmp_path / "nowhere" / "out.png"
    with pytest.raises(SystemExit) as exc:
        induction_plot.main([str(runs), "--out", str(missing)])
    assert f"{missing}: its folder does not exist" in str(exc.value)
    with pytest.raises(SystemExit):  # argparse's error: exit status 2
        induction.main(["--cases", "rand-4-s0", "--no-peer", "--json", str(missing)])
    assert not missing.parent.exists()
