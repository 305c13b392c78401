"""deeprm.recording: a rerun recording written, then read back with rerun's own reader."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from deeprm.envs.named import get_map
from deeprm.recording import Recorder, recorded_times
from deeprm.rm.io_json import to_dict
from deeprm.rm.library import three_buttons_local
from deeprm.scene import metric_values, rm_graph
from tests import train_cli
from tests.train_cli import rows, train_here

ROOT = Path(__file__).resolve().parents[1]
FLAGS = ["yellow", "green", "red", "a2_on_red", "a3_on_red", "goal"]


def three_buttons_episode(n_steps: int = 15, step: int = 400) -> dict:
    """A hand-made ThreeButtons episode in the last_eval.json format: A1 presses yellow at
    t=2, A2 walks through the yellow door and presses green at t=8, A3 then heads for red."""
    a1 = [(0, 0), (0, 1), (0, 2)] + [(1, 2), (2, 2), (3, 2)] + [(4, 2)] * 20
    a2 = [(0, 5)] * 3 + [(1, 5), (2, 5), (3, 5), (4, 5), (5, 5), (5, 6)] + [(6, 6)] * 20
    a3 = [(0, 8)] * 9 + [(1, 8), (2, 8), (3, 8), (4, 8), (5, 8), (6, 8), (6, 9)] + [(6, 9)] * 10
    positions = [[list(a1[t]), list(a2[t]), list(a3[t])] for t in range(n_steps + 1)]
    labels = [["by"] if t == 2 else ["bg"] if t == 8 else [] for t in range(n_steps + 1)]
    flags = [[t >= 2, t >= 8, False, False, False, False] for t in range(n_steps + 1)]
    states = [[int(t >= 2), int(t >= 2) + int(t >= 8), int(t >= 8)] for t in range(n_steps + 1)]
    return {"step": step, "task": "three-buttons", "success": False, "steps": n_steps,
            "positions": positions, "rm_states": states, "flags": flags, "flag_names": FLAGS,
            "labels": labels, "rms": [to_dict(three_buttons_local(i)) for i in range(3)]}


def test_metric_values_flattens_a_metrics_row():
    row = {"step": 400, "team_success": 0.5, "team_steps": 12.0, "loss": None,
           "epsilon": [0.3, 0.4], "rm_states": [2, 3], "replay": None}
    assert metric_values(row) == {
        "team_success": 0.5, "team_steps": 12.0, "loss": None, "epsilon/agent1": 0.3,
        "epsilon/agent2": 0.4, "rm_states/agent1": 2.0, "rm_states/agent2": 3.0,
        "replay": None}


def test_rm_graph_has_states_then_one_formula_node_per_edge():
    rm = three_buttons_local(1)
    g = rm_graph(rm)
    assert g.ids[:g.n_states] == list(rm.states) and len(g.ids) == len(rm.states) + len(rm.edges)
    assert g.labels[0] == "u0 (start)" and g.labels[g.n_states - 1] == "uA (accept)"
    assert set(g.labels[g.n_states:]) == {e.formula_str for e in rm.edges}
    assert len(g.edges) == 2 * len(rm.edges) and len(set(g.positions)) == len(g.ids)
    assert g.positions[rm.states.index(rm.uA)][0] == max(x for x, _ in g.positions[:g.n_states])


def test_recording_round_trip(tmp_path):
    rec = Recorder(tmp_path)
    for step in (1, 2, 3):
        rec.log_scalars(step, metric_values({"step": step, "team_success": step / 3,
                                             "loss": None, "epsilon": [0.5, 0.4, 0.3]}))
    rec.log_rm(0, three_buttons_local(0), 0)
    rec.log_rm(1, three_buttons_local(1), 2)
    gridmap = get_map("three-buttons")
    rec.log_episode(3, gridmap, three_buttons_episode(6, step=3))
    rec.log_episode(5, gridmap, three_buttons_episode(4, step=5))  # shorter: held to t=6
    rec.close()
    rec.close()  # idempotent
    path = tmp_path / "recording.rrd"
    times = recorded_times(path)
    steps = {"step": [1, 2, 3]}
    assert times["metrics/team_success"] == steps and times["metrics/epsilon/agent3"] == steps
    assert "metrics/loss" not in times  # None values are skipped
    assert times["rms/agent1"] == {"step": [0]} and times["rms/agent2"] == {"step": [2]}
    assert times["rms/agent2/text"] == {"step": [2]} and "rms/agent3" not in times
    episode = {"episode_t": list(range(7)), "step": [3, 5]}
    for entity in ("episode/agents", "episode/trails", "episode/label", "episode/grid/doors",
                   "episode/rm/agent1", "episode/rm/agent2", "episode/rm/agent3"):
        assert times[entity] == episode, entity
    for entity in ("walls", "floor", "buttons", "goals"):
        assert times[f"episode/grid/{entity}"] == {}  # static layout
    assert "episode/grid/rendezvous" not in times


def test_recording_contents_read_back(tmp_path):
    from rerun.chunk import RrdReader

    rec = Recorder(tmp_path, name="x.rrd")
    rec.log_episode(7, get_map("three-buttons"), three_buttons_episode(10))
    rec.close()
    chunks = {c.entity_path: c.to_record_batch() for c in RrdReader(tmp_path / "x.rrd").stream()
              if c.num_rows > 1}
    label = chunks["/episode/label"]
    texts = [t[0] for t in label.column("TextDocument:text").to_pylist()]
    assert "label: {by}" in texts[2] and "A1: u1  A2: u1  A3: u0" in texts[2]
    agents = chunks["/episode/agents"].column("Points2D:positions").to_pylist()
    assert len(agents) == 11 and agents[0][0] == pytest.approx([0.5, 0.5])  # (col, row) + .5
    doors = chunks["/episode/grid/doors"].column("Boxes2D:colors").to_pylist()
    assert len({c & 0xFF for c in doors[0]}) == 1 and len({c & 0xFF for c in doors[10]}) == 2


def test_off_mode_writes_nothing_and_never_imports_rerun(tmp_path):
    code = (
        "import sys; from pathlib import Path\n"
        "from deeprm.recording import Recorder\n"
        "from deeprm.envs.named import get_map\n"
        "from deeprm.rm.library import three_buttons_local\n"
        "from tests.test_recording import three_buttons_episode\n"
        f"r = Recorder(Path({str(tmp_path)!r}), 'off')\n"
        "r.log_scalars(1, {'loss': 1.0}); r.log_rm(0, three_buttons_local(0), 1)\n"
        "r.log_episode(1, get_map('three-buttons'), three_buttons_episode(3)); r.close()\n"
        "assert not r.enabled and 'rerun' not in sys.modules, sorted(sys.modules)\n")
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(ValueError, match="rerun mode"):
        Recorder(tmp_path, "live")


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="display check is Linux's")
def test_spawn_without_a_display_saves_the_file(tmp_path, monkeypatch):
    for var in ("DISPLAY", "WAYLAND_DISPLAY", "WAYLAND_SOCKET"):
        monkeypatch.delenv(var, raising=False)
    with pytest.warns(UserWarning, match="no display"):
        rec = Recorder(tmp_path, "spawn")
    rec.log_scalars(4, {"loss": 0.25})
    rec.close()
    assert recorded_times(tmp_path / "recording.rrd")["metrics/loss"] == {"step": [4]}


def train(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    return train_cli.train(*args, "--no-progress", check=check)


TINY = ["--task", "rendezvous", "--rm", "learnt", "--steps", "400", "--eval-every", "200",
        "--eval-max-steps", "20", "--eval-episodes", "2", "--learning-starts", "100"]


def test_training_run_records(learnt_run, tmp_path):
    """The shared learnt run's recording: the metrics at every evaluation, each RM from the
    step it was learnt on (as the run's rms/ folder names them, a relearnt one included),
    the evaluation episodes frame by frame; replay draws it; --rerun off records nothing."""
    from deeprm.replay import main as replay

    times = recorded_times(learnt_run / "recording.rrd")
    evals = [r["step"] for r in rows(learnt_run)]
    assert evals == [400, 800, 1200, 1600]
    assert times["metrics/team_success"] == {"step": evals}
    assert times["metrics/epsilon/agent2"] == {"step": evals}
    for agent in (1, 2):
        learnt = sorted(int(p.stem.split("step")[1])
                        for p in (learnt_run / "rms" / f"agent{agent}").glob("rm*.json"))
        assert times[f"rms/agent{agent}"] == {"step": learnt}
    assert len(times["rms/agent1"]["step"]) > 1  # agent 1 relearns its RM in this run
    episode = json.loads((learnt_run / "last_eval.json").read_text())
    assert times["episode/agents"]["step"] == evals
    assert times["episode/agents"]["episode_t"][-1] >= len(episode["positions"]) - 1
    assert times["episode/grid/rendezvous"] == {}
    assert replay([str(learnt_run)]) == 0 and (learnt_run / "replay.png").is_file()
    off = tmp_path / "off"
    assert train_here(*TINY, "--out", str(off), "--rerun", "off", "--no-progress") == 0
    assert not list(off.glob("*.rrd"))


@pytest.mark.slow  # a killed run, then resumed
def test_resumed_run_records_to_a_new_file(tmp_path):
    out = tmp_path / "run"
    proc = train(*TINY, "--out", str(out), "--checkpoint-minutes", "0", "--debug-kill-at", "200",
                 check=False)
    assert proc.returncode == -9
    with pytest.warns(Warning, match="no footer"):  # killed: flushed, but never finalised
        killed = recorded_times(out / "recording.rrd")
    assert killed["metrics/team_success"] == {"step": [200]}
    train("--resume", str(out))
    times = recorded_times(out / "recording-resumed-200.rrd")
    assert times["metrics/team_success"] == {"step": [400]}
    assert times["rms/agent1"]["step"][0] <= 200 and times["rms/agent2"]["step"][0] <= 200
    with pytest.warns(Warning, match="no footer"):
        assert recorded_times(out / "recording.rrd") == killed  # not clobbered
