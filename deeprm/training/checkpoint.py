"""Checkpoints as plain data, loaded with ``torch.load(weights_only=True)``.

A checkpoint holds tensors and plain containers only (dicts, lists, tuples, str, int, float,
bool, None), so loading one never runs code from the file. The few objects a run's state
holds are written as tagged plain data and rebuilt on load:

* a ``TensorDict`` as its nested dict of tensors and its batch size;
* a :class:`~deeprm.rm.RewardMachine` as its JSON form (:func:`deeprm.rm.io_json.to_dict`);
* a :class:`~deeprm.induction.traces.TraceSet` as its goal traces and the incomplete traces
  that are not strict prefixes of a goal trace (``add_goal`` rebuilds those);
* the agent's statistics and RM history as dicts; numpy arrays as lists.

The file is ``{"format": FORMAT, "version": VERSION, "config": <config.json text>,
"state": ...}``; anything else (a damaged, foreign or older file) is one
:class:`CheckpointError` naming the file.
"""

from __future__ import annotations

import dataclasses
import io
import os
from collections import OrderedDict
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tensordict import TensorDict

from deeprm.induction.traces import TraceSet
from deeprm.rm import RewardMachine
from deeprm.rm.io_json import from_dict, to_dict
from deeprm.training import faults

FORMAT, VERSION = "deeprm-checkpoint", 3
NAME = "checkpoint.pt"
TAG = "__kind__"


class CheckpointError(ValueError):
    """A checkpoint that cannot be loaded (the message names the file and the reason)."""


def save(run_dir: Path, state: dict, config_json: str) -> None:
    """Write ``run_dir/checkpoint.pt`` atomically: a temporary file, then a rename."""
    buf = io.BytesIO()
    torch.save({"format": FORMAT, "version": VERSION, "config": config_json,
                "state": encode(state)}, buf)
    data = buf.getvalue()
    tmp = run_dir / (NAME + ".tmp")
    with open(tmp, "wb") as f:
        f.write(data[: len(data) // 2])
        faults.point("checkpoint")  # tests: killed with half a checkpoint written
        f.write(data[len(data) // 2:])
    os.replace(tmp, run_dir / NAME)


def load(run_dir: Path) -> tuple[dict, str]:
    """``(state, config_json)`` of ``run_dir/checkpoint.pt``; :class:`CheckpointError` if it
    is damaged, foreign or of another format version."""
    path = run_dir / NAME
    try:
        raw = torch.load(path, weights_only=True, map_location="cpu")
    except Exception as e:  # noqa: BLE001 - torch raises many kinds for a bad file
        reason = str(e).splitlines()[0][:200] if str(e) else type(e).__name__
        if "Weights only load failed" in str(e):  # never suggest torch's unsafe way round
            reason = "it holds objects other than tensors and plain data; refused unread"
        raise CheckpointError(f"{path}: not a readable checkpoint ({reason}); "
                              "start the run again with --overwrite") from None
    if not isinstance(raw, dict) or raw.get("format") != FORMAT:
        raise CheckpointError(f"{path}: not a deeprm checkpoint (written by an older deeprm or "
                              "another program); start the run again with --overwrite")
    if raw.get("version") != VERSION:
        raise CheckpointError(f"{path}: checkpoint format version {raw.get('version')!r}, this "
                              f"deeprm reads version {VERSION}; start the run again with "
                              "--overwrite")
    try:
        return decode(raw["state"]), str(raw["config"])
    except (KeyError, TypeError, ValueError, IndexError) as e:
        raise CheckpointError(f"{path}: damaged checkpoint ({type(e).__name__}: {e})") from None


def exists(run_dir: Path) -> bool:
    return (run_dir / NAME).exists()


# -- plain data ------------------------------------------------------------------------------
def encode(obj: Any) -> Any:
    """``obj`` as tensors and plain containers (see the module docstring)."""
    from deeprm.training.agent import AgentStats, RMEvent

    if isinstance(obj, torch.Tensor) or obj is None or isinstance(obj, (str, int, float)):
        return obj
    if isinstance(obj, TensorDict):
        return {TAG: "tensordict", "data": encode(obj.to_dict()),
                "batch_size": list(obj.batch_size)}
    if isinstance(obj, RewardMachine):
        return {TAG: "rm", "data": to_dict(obj)}
    if isinstance(obj, TraceSet):
        return {TAG: "traces", **_traces(obj)}
    if isinstance(obj, AgentStats):
        fields = {f.name: encode(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
        return {TAG: "stats", **fields}
    if isinstance(obj, RMEvent):
        return {TAG: "rm_event", "step": obj.step, "rm": encode(obj.rm),
                "seconds": obj.seconds, "examples": obj.examples}
    if isinstance(obj, np.ndarray):
        return {TAG: "ndarray", "data": obj.tolist(), "dtype": str(obj.dtype)}
    if isinstance(obj, dict):
        if TAG in obj:
            raise ValueError(f"a checkpoint dict may not use the key {TAG!r}")
        return _like(obj, {k: encode(v) for k, v in obj.items()})
    if isinstance(obj, tuple):
        return tuple(encode(v) for v in obj)
    if isinstance(obj, list):
        return [encode(v) for v in obj]
    raise TypeError(f"cannot write a {type(obj).__name__} into a checkpoint")


def decode(obj: Any) -> Any:
    """The inverse of :func:`encode`."""
    from deeprm.training.agent import AgentStats, RMEvent

    if isinstance(obj, tuple):
        return tuple(decode(v) for v in obj)
    if isinstance(obj, list):
        return [decode(v) for v in obj]
    if not isinstance(obj, dict):
        return obj
    kind = obj.get(TAG)
    if kind is None:
        return _like(obj, {k: decode(v) for k, v in obj.items()})
    if kind == "tensordict":
        return TensorDict(decode(obj["data"]), batch_size=obj["batch_size"])
    if kind == "rm":
        return from_dict(obj["data"])
    if kind == "traces":
        props = obj["propositions"]
        ts = TraceSet(tuple(props) if props is not None else None)
        for t in obj["goal"]:
            ts.add_goal(t)
        for t in obj["incomplete"]:
            ts.add_incomplete(t)
        return ts
    if kind == "stats":
        return AgentStats(**{k: decode(v) for k, v in obj.items() if k != TAG})
    if kind == "rm_event":
        return RMEvent(obj["step"], decode(obj["rm"]), obj["seconds"], obj["examples"])
    if kind == "ndarray":
        return np.array(obj["data"], dtype=obj["dtype"])
    raise ValueError(f"unknown kind {kind!r}")


def _like(original: dict, items: dict) -> dict:
    """``items`` as an OrderedDict with ``original``'s ``_metadata`` where ``original`` is
    one (torch and TensorDict state dicts keep batch sizes there), else as a dict."""
    if not isinstance(original, OrderedDict):
        return items
    out = OrderedDict(items)
    if hasattr(original, "_metadata"):
        out._metadata = original._metadata  # type: ignore[attr-defined]
    return out


def _traces(ts: TraceSet) -> dict:
    """A trace set's goal traces and its incomplete traces that no goal trace implies."""
    trie: dict = {}
    goal, incomplete = [], []
    for outcome, trace in ts:
        labels = [sorted(label) for label in trace]
        if outcome == "goal":
            goal.append(labels)
            node = trie
            for label in trace:
                node = node.setdefault(label, {})
        else:
            node = trie
            for label in trace:
                node = node.get(label)
                if node is None:
                    break
            # a strict prefix of a goal trace has a child in the goal traces' trie
            if not node:
                incomplete.append(labels)
    props = list(ts.propositions) if ts.propositions is not None else None
    return {"propositions": props, "goal": goal, "incomplete": incomplete}
