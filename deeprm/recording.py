"""Rerun recordings of a training run (the only module that imports ``rerun``).

``Recorder(run_dir, mode)`` writes ``run_dir/recording.rrd`` (mode ``save``), also streams it
to a viewer it spawns (``spawn``), or does nothing and never imports rerun (``off``). Open a
recording with ``rerun run_dir/recording.rrd``. Coordinates are the map's: x = column,
y = row (down), one unit per cell. Agents are 0-indexed in the API, 1-based in the paths.
``train.py --resume`` records to a new ``recording-resumed-<step>.rrd`` (the killed run's
file, flushed at every evaluation but without a footer, is kept as it is).

Timeline ``step`` (training steps per agent):

    metrics/<key>[/agent<i>]     Scalars: each metrics.jsonl field (lists: one per agent)
    rms/agent<i>                 GraphNodes + GraphEdges: each RM the agent switches to, at
                                 the step of the switch (an edge's formula is a small node
                                 on it; u0 is blue, uA green)
    rms/agent<i>/text            TextDocument: the same RM in the text format

Timeline ``episode_t`` (each row also carries ``step``, the evaluation's training step):
the first greedy team episode of each evaluation (``last_eval.json``), one row per t.
A shorter episode repeats its last frame up to the longest one logged before, so that the
newest evaluation wins at every t.

    episode/grid/{floor,walls,buttons,goals,rendezvous}   static: the layout (boxes, points)
    episode/grid/doors           Boxes2D: door tiles in their colour, faded once open
    episode/agents               Points2D: the agents' cells, labelled A1..An
    episode/trails               LineStrips2D: the last few cells of each agent
    episode/label                TextDocument: t, the team label and every agent's RM state
    episode/rm/agent<i>          GraphNodes + GraphEdges: the agent's RM, current state orange
"""

from __future__ import annotations

import os
import shutil
import sys
import uuid
import warnings
from pathlib import Path
from typing import Any

from deeprm.envs.layout import GridMap
from deeprm.rm.io_json import from_dict
from deeprm.rm.machine import RewardMachine
from deeprm.scene import (
    CURRENT_RGB,
    DOOR_RGB,
    FLOOR_RGB,
    RENDEZVOUS_RGB,
    WALL_RGB,
    Graph,
    agent_rgb,
    door_open,
    frame_text,
    rm_graph,
)

MODES = ("save", "spawn", "off")
RECORDING = "recording.rrd"
TRAIL = 8  # cells of trail behind each agent

def _has_display() -> bool:
    return not sys.platform.startswith("linux") or any(
        os.environ.get(k) for k in ("DISPLAY", "WAYLAND_DISPLAY", "WAYLAND_SOCKET"))


class Recorder:
    """A run's rerun recording; every method is a no-op in mode ``off``."""

    def __init__(self, run_dir: Path, mode: str = "save", *, name: str = RECORDING) -> None:
        if mode not in MODES:
            raise ValueError(f"rerun mode must be one of {', '.join(MODES)}, got {mode!r}")
        self.mode, self.path = mode, Path(run_dir) / name
        self._longest = 0
        self._static_done = self._flush_warned = False
        if mode == "off":
            self.rec = None
            return
        import rerun as rr

        self.rr = rr
        self.rec = rr.RecordingStream("deeprm", recording_id=uuid.uuid4())
        spawned = False
        if mode == "spawn" and not _has_display():
            warnings.warn(f"no display to spawn the rerun viewer on; saving {self.path} only",
                          stacklevel=2)
        elif mode == "spawn":
            exe = shutil.which("rerun") or Path(sys.executable).with_name("rerun")  # the venv's
            try:
                rr.spawn(connect=False, recording=self.rec, executable_path=str(exe))
                self.rec.set_sinks(rr.GrpcSink(), rr.FileSink(self.path))
                spawned = True
            except Exception as err:  # no viewer binary or no display: save the file only
                first = str(err).strip().splitlines()[0] if str(err).strip() else repr(err)
                warnings.warn(f"could not spawn the rerun viewer ({first}); saving {self.path} "
                              "only", stacklevel=2)
        if not spawned:
            self.rec.save(self.path)
        self.rec.send_recording_name(Path(run_dir).name)

    @property
    def enabled(self) -> bool:
        return self.rec is not None

    def _at(self, step: int) -> None:
        self.rec.reset_time()
        self.rec.set_time("step", sequence=int(step))

    def log_scalars(self, step: int, values: dict[str, float | None]) -> None:
        """``values[key]`` at ``metrics/key`` on timeline ``step``; None values are skipped.

        The last call of an evaluation: it flushes, so a killed run keeps what was logged."""
        if self.rec is None:
            return
        self._at(step)
        for key, value in values.items():
            if value is not None:
                self.rec.log(f"metrics/{key}", self.rr.Scalars(float(value)))
        self._flush()

    def _flush(self) -> None:
        try:
            self.rec.flush()
        except RuntimeError as err:  # e.g. a spawned viewer that went away: the file goes on
            if not self._flush_warned:
                warnings.warn(f"rerun: {err}", stacklevel=3)
                self._flush_warned = True

    def log_rm(self, agent: int, rm: RewardMachine, step: int) -> None:
        """Agent ``agent`` (0-indexed) switched to ``rm`` at ``step``: ``rms/agent{agent+1}``."""
        if self.rec is None:
            return
        from deeprm.rm import dumps

        self._at(step)
        path = f"rms/agent{agent + 1}"
        self._log_graph(path, rm_graph(rm))
        self.rec.log(f"{path}/text", self.rr.TextDocument(dumps(rm, "text")))

    def _log_graph(self, path: str, g: Graph) -> None:
        rr = self.rr
        self.rec.log(path, rr.GraphNodes(g.ids, labels=g.labels, positions=g.positions,
                                         colors=g.colours, radii=g.radii, show_labels=True),
                     rr.GraphEdges(g.edges, graph_type="directed"))

    def _log_layout(self, m: GridMap) -> None:
        rr, log = self.rr, self.rec.log
        log("episode/grid/floor", rr.Boxes2D(mins=[(0, 0)], sizes=[(m.width, m.height)],
                                             colors=[FLOOR_RGB], draw_order=0.0), static=True)
        walls = sorted(m.walls)
        if walls:
            log("episode/grid/walls", rr.Boxes2D(
                mins=[(c, r) for r, c in walls], sizes=[(1, 1)] * len(walls),
                colors=[WALL_RGB] * len(walls), draw_order=1.0), static=True)
        marks: dict[str, list[tuple[tuple[int, int], tuple[int, ...], str]]] = {
            "buttons": [(cell, DOOR_RGB.get(k, (0, 0, 0)), f"{k} button")
                        for k, cell in m.buttons.items()],
            "goals": ([(m.goal, (0, 0, 0), "G")] if m.goal else [])
            + [(cell, agent_rgb(i), f"G{i + 1}") for i, cell in enumerate(m.goals)],
            "rendezvous": [(m.rendezvous, RENDEZVOUS_RGB, "W")] if m.rendezvous else []}
        for kind, items in marks.items():
            if items:
                log(f"episode/grid/{kind}", rr.Points2D(
                    [(c + 0.5, r + 0.5) for (r, c), _, _ in items], radii=0.3,
                    colors=[rgb for _, rgb, _ in items], labels=[text for _, _, text in items],
                    draw_order=2.0), static=True)

    def log_episode(self, step: int, gridmap: GridMap, episode: dict[str, Any]) -> None:
        """An episode in the ``last_eval.json`` format on timeline ``episode_t`` at ``step``.

        What is constant over the episode is logged once at t = 0, what changes every t."""
        if self.rec is None:
            return
        rr, log = self.rr, self.rec.log
        if not self._static_done:
            self._log_layout(gridmap)
            self._static_done = True
        positions = episode["positions"]
        last, n = len(positions) - 1, len(positions[0])
        frames = [min(t, last) for t in range(max(last + 1, self._longest))]
        self._longest = len(frames)
        index = [rr.TimeColumn("episode_t", sequence=range(len(frames))),
                 rr.TimeColumn("step", sequence=[int(step)] * len(frames))]

        def send(path: str, columns: Any, per_frame: int = 1) -> None:
            columns = columns.partition([per_frame] * len(frames))
            self.rec.send_columns(path, indexes=index, columns=columns)

        self._at(step)
        self.rec.set_time("episode_t", sequence=0)
        colours = [agent_rgb(i) for i in range(n)]
        log("episode/agents", rr.Points2D.from_fields(
            colors=colours, labels=[f"A{i + 1}" for i in range(n)], radii=[0.35] * n,
            draw_order=4.0))
        log("episode/trails", rr.LineStrips2D.from_fields(
            colors=colours, radii=[0.06] * n, draw_order=3.0))
        tiles = [(c, cell) for c in sorted(gridmap.doors) for cell in sorted(gridmap.doors[c])]
        if tiles:
            log("episode/grid/doors", rr.Boxes2D(
                centers=[(c + 0.5, r + 0.5) for _, (r, c) in tiles],
                half_sizes=[(0.5, 0.5)] * len(tiles), draw_order=1.5))
        graphs = [rm_graph(from_dict(data)) for data in episode["rms"]]
        for i, g in enumerate(graphs):
            self._log_graph(f"episode/rm/agent{i + 1}", g)
        self.rec.reset_time()
        centres = [[(c + 0.5, r + 0.5) for r, c in positions[t]] for t in frames]
        send("episode/agents", rr.Points2D.columns(
            positions=[p for frame in centres for p in frame]), n)
        send("episode/trails", rr.LineStrips2D.columns(strips=[
            [centres[f][i] for f in range(max(0, k - TRAIL), k + 1)]
            for k in range(len(frames)) for i in range(n)]), n)
        send("episode/label", rr.TextDocument.columns(
            text=[frame_text(episode, t) for t in frames]))
        if tiles:
            send("episode/grid/doors", rr.Boxes2D.columns(colors=[
                (*DOOR_RGB.get(c, (0, 0, 0)), 60 if door_open(episode, c, t) else 255)
                for t in frames for c, _ in tiles]), len(tiles))
        for i, g in enumerate(graphs):
            send(f"episode/rm/agent{i + 1}", rr.GraphNodes.columns(colors=[
                CURRENT_RGB if k == episode["rm_states"][t][i] else rgb
                for t in frames for k, rgb in enumerate(g.colours)]), len(g.ids))

    def close(self) -> None:
        """Flush everything and finalise the file (its footer); the recorder is then off."""
        if self.rec is None:
            return
        self._flush()
        self.rec.disconnect()
        self.rec = None


def recorded_times(path: Path) -> dict[str, dict[str, list[int]]]:
    """Read an .rrd back: ``{entity path: {timeline: sorted time points}}`` (static: {})."""
    from rerun.chunk import RrdReader

    out: dict[str, dict[str, set[int]]] = {}
    for chunk in RrdReader(path).stream():
        entity = chunk.entity_path.lstrip("/")
        times = out.setdefault(entity, {})
        batch = chunk.to_record_batch()
        for name in chunk.timeline_names:
            if name in ("step", "episode_t"):
                values = batch.column(name).to_pylist()
                times.setdefault(name, set()).update(v for v in values if v is not None)
    return {e: {k: sorted(v) for k, v in tl.items()} for e, tl in out.items()}
