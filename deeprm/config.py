"""Run configuration: one frozen dataclass, named presets, parsed by ``train.py`` with tyro.

``--steps`` counts environment transitions *per agent* (the paper's x-axis): each training
iteration steps every agent's batch of ``n_envs`` isolated envs once, so an iteration is
``n_envs`` transitions per agent.
"""

from __future__ import annotations

import dataclasses
import json
import math
import types
import typing
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

RM_MODES = ("learnt", "provided", "none", "global")
MAX_CONFIG_BYTES = 1 << 20  # a config.json is a few KiB: more is not one


class ConfigError(ValueError):
    """An impossible setting, or a config file that is not a Config (names file and field)."""


@dataclass(frozen=True)
class Config:
    """Multi-agent QRM with reward machines learnt from traces (the paper's Algorithm 1)."""

    task: str = "rendezvous"
    """Map: a named map (three-buttons, rendezvous, rendezvous-3..10), a generated map
    (three-buttons-<size>, rendezvous-<size>x<agents>) or a .map file."""
    rm: Literal["learnt", "provided", "none", "global"] = "learnt"
    """learnt: Algorithm 1; provided: the paper's hand-made local RMs; none: a 2-state RM
    reaching uA when the sub-task is done; global: learn one RM from team traces, project."""
    agent: Literal["deep", "tabular"] = "deep"
    """deep: DQN with RM-state heads; tabular: exact Q-tables over (cell, u), small maps."""
    seed: int = 0
    """Seeds torch, numpy, Python and every env: the same seed gives the same metrics."""
    steps: int = 100_000
    """Environment transitions per agent."""
    out: Path | None = None
    """Run directory (default: runs/<task>-<rm>-<agent>-s<seed>)."""
    resume: Path | None = None
    """Continue the killed run in this directory (its config.json wins)."""
    device: Literal["cpu", "cuda"] = "cpu"
    """Where the envs, RMs, replay and Q-networks live (cuda: checked up front, one clear
    error without a GPU)."""

    # environments
    labelling: Literal["physical", "gated"] = "physical"
    """physical: events fire on the physical change at any task stage (the seed paper's
    implementation); gated: only at the stage where they matter (the original's)."""
    n_envs: int = 4
    """Isolated envs per agent, stepped as one batch."""
    max_steps: int = 1000
    """Episode cap T in the isolated envs (the original: 1000)."""
    sync_prob: float = 0.3
    """Isolated envs: per step where a teammate's event is possible, the probability that
    the simulated teammate makes it (shared propositions synchronise)."""
    slip: float = 0.02
    """Probability that a move turns 90 degrees, left or right alike (the spec: 0.02)."""

    # deep Q-learning
    qnet: Literal["heads", "per-state"] = "per-state"
    """per-state: one small net per RM state, stacked (default: faster to team success in
    benchmarks/learning.py); heads: a shared torso with one linear head per RM state."""
    hidden: int = 64
    """Width of the Q-networks' hidden layer."""
    embed: int = 32
    """Size of the row and column embeddings of an agent's cell."""
    lr: float = 1e-3
    """Adam's learning rate."""
    gamma: float = 0.9
    """Discount factor, in (0, 1)."""
    batch_size: int = 128
    """Replayed transitions per gradient step (each relabelled for every RM state)."""
    buffer_size: int = 100_000
    """Replay capacity per agent, in transitions (labels kept, not RM states)."""
    learning_starts: int = 500
    """Transitions per agent before the first gradient step."""
    target_update: int = 100
    """Gradient steps between hard target-network updates (TorchRL's HardUpdate)."""
    tau: float = 0.0
    """Polyak target updates (TorchRL's SoftUpdate): the target moves a fraction tau to the
    online network every gradient step, instead of hard copies. 0: hard copies."""
    eps_start: float = 1.0
    """Epsilon-greedy exploration at the start of the schedule."""
    eps_end: float = 0.05
    """Epsilon at the end of the schedule and after it."""
    eps_decay: int = 10_000
    """Transitions per agent over which epsilon decays linearly."""
    double: bool = False
    """Double DQN targets."""
    advantage: float = 0.0
    """Advantage learning (Baird 1999; Bellemare et al. 2016; beyond the paper): the target
    of Q(s, u, a) loses advantage * (max_a' Qbar(s, u, a') - Qbar(s, u, a)), which widens
    the gap between the best action and the rest (the greedy policy keeps the optimal
    actions). 0: plain Q-learning."""
    n_step: int = 1
    """n-step QRM targets (beyond the paper): each replayed transition carries the next n
    labels, relabelled from every RM state u along the n steps (reward on entering uA,
    bootstrap gamma^n max Qbar(s_{t+n}, u_n)); uncorrected off-policy returns, as in
    Rainbow. 1: the paper's one-step QRM."""
    teammate_coins: bool = True
    """Relabel replayed transitions with the simulated teammates' coin whatever the hidden
    progress (deeprm/envs/teammates.py; beyond the paper, which relabels with the observed
    label: --no-teammate-coins)."""
    eps_restart: bool = False
    """Restart the epsilon schedule whenever the RM changes and Q is reset (beyond the
    paper; otherwise a late relearn leaves fresh Q-functions exploring at eps_end)."""
    warm_start: bool = False
    """On an RM change keep the torso and the heads of surviving states (beyond the paper,
    which resets the Q-functions)."""

    # tabular QRM (the original's hyperparameters)
    alpha: float = 0.8
    """Step size of the tabular Q-updates."""
    beta: float = 50.0
    """Boltzmann inverse temperature of the tabular agent's exploration."""

    # RM induction
    induction_timeout: float = 120.0
    """Seconds per inducer call before giving up at the current state count."""
    max_rm_states: int = 12
    """Most RM states the inducer may try before it gives up on a call."""
    necessary_events: Literal["shared", "all", "off"] = "shared"
    """Treat events seen in every goal trace as necessary: each goal trace without one of
    them is an extra incomplete example (deeprm/induction/necessary.py; beyond the paper).
    shared: only events another agent also owns (the teammates' progress, which the
    agent's position cannot show); all: every event (the three-buttons preset: the
    paper's RMs); off: the observed traces only, as the paper's learner (the minimal
    ThreeButtons RMs are then 2-state). Used by --rm learnt; --rm global learns from the
    team traces alone."""
    global_episodes: int = 1_000
    """--rm global: random team episodes collected to learn the global RM from."""

    # evaluation and run
    eval_every: int = 2_000
    """Transitions per agent between team evaluations."""
    eval_episodes: int = 10
    """Team episodes per evaluation (greedy actions, the agents acting together)."""
    eval_max_steps: int = 1_000
    """Step cap of an evaluation episode."""
    checkpoint_minutes: float = 5.0
    """Wall-clock minutes between checkpoints (taken at evaluation points; 0: every one)."""
    threads: int = 1
    """torch CPU threads."""
    progress: bool = True
    """A progress bar with steps/s, team success, steps to goal and RM sizes."""
    rerun: Literal["save", "spawn", "off"] = "save"
    """Rerun recording of metrics, RMs and evaluation episodes: save: <out>/recording.rrd;
    spawn: also stream it to a rerun viewer; off: none (deeprm/recording.py)."""
    overwrite: bool = False
    """Replace an existing run in the --out directory."""
    debug_kill_at: int = 0
    """Tests only: SIGKILL the process at the first evaluation at or after this step."""

    def validate(self) -> Config:
        """Raise ConfigError naming the first impossible setting; returns self."""
        positive = ("steps", "n_envs", "max_steps", "hidden", "embed", "batch_size",
                    "buffer_size", "target_update", "eval_every", "eval_episodes",
                    "eval_max_steps", "threads", "max_rm_states", "global_episodes", "n_step")
        for name in positive:
            if getattr(self, name) < 1:
                raise ConfigError(f"--{name.replace('_', '-')} must be >= 1, "
                                 f"got {getattr(self, name)}")
        checks = [
            (0 < self.gamma < 1, "--gamma must be in (0, 1)"),
            (self.lr > 0, "--lr must be positive"),
            (0 <= self.tau < 1, "--tau must be in [0, 1)"),
            (0 <= self.eps_end <= self.eps_start <= 1, "need 0 <= --eps-end <= --eps-start <= 1"),
            (0 < self.alpha <= 1, "--alpha must be in (0, 1]"),
            (0 <= self.sync_prob <= 1, "--sync-prob must be in [0, 1]"),
            (0 <= self.slip < 1, "--slip must be in [0, 1)"),
            (self.induction_timeout > 0, "--induction-timeout must be positive"),
            (self.checkpoint_minutes >= 0, "--checkpoint-minutes must be >= 0"),
            (self.max_rm_states >= 2, "--max-rm-states must be >= 2"),
            (0 <= self.advantage < 1, "--advantage must be in [0, 1)"),
            (self.n_step == 1 or self.agent == "deep",
             "--n-step > 1 needs --agent deep (the tabular agent updates online)"),
        ]
        # inf: induction_timeout and checkpoint_minutes mean "never"; nan means nothing
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if isinstance(value, float) and (math.isnan(value) or (
                    math.isinf(value) and f.name not in ("induction_timeout",
                                                         "checkpoint_minutes"))):
                checks.insert(0, (False, f"--{f.name.replace('_', '-')} must be a finite "
                                         f"number, got {value}"))
        for ok, message in checks:
            if not ok:
                raise ConfigError(message)
        if self.device == "cuda":
            import torch

            if not torch.cuda.is_available():
                raise ConfigError(f"--device cuda: no CUDA device here (torch {torch.__version__}"
                                 f"{'' if torch.version.cuda else ', a CPU-only build'}); "
                                 "use --device cpu")
        return self

    def run_dir(self) -> Path:
        if self.out is not None:
            return Path(self.out)
        return Path("runs") / f"{self.task}-{self.rm}-{self.agent}-s{self.seed}"

    def to_json(self) -> str:
        data = {k: (str(v) if isinstance(v, Path) else v)
                for k, v in dataclasses.asdict(self).items()}
        return json.dumps(data, indent=2, sort_keys=True)

    @classmethod
    def from_json(cls, text: str, source: str = "<config>") -> Config:
        """A Config from ``to_json``'s text; ConfigError naming ``source`` and the field for
        anything else (not JSON, not an object, a value of the wrong type). Fields missing
        from the text take their defaults; unknown keys are refused."""
        try:
            data = json.loads(text)
        except json.JSONDecodeError as e:
            raise ConfigError(f"{source}:{e.lineno}: not valid JSON: {e.msg}") from None
        except (ValueError, RecursionError) as e:  # huge integers, deep nesting
            raise ConfigError(f"{source}: not a config: {str(e)[:100]}") from None
        if not isinstance(data, dict):
            raise ConfigError(f"{source}: expected a JSON object of settings, "
                              f"got {type(data).__name__}")
        hints = typing.get_type_hints(cls)
        unknown = sorted(set(data) - set(hints))
        if unknown:
            raise ConfigError(f"{source}: unknown setting(s) {', '.join(map(repr, unknown))}")
        fields = {}
        for key, value in data.items():
            if not _fits(value, hints[key]):
                raise ConfigError(f"{source}: {key!r} must be {_describe(hints[key])}, "
                                  f"got {json.dumps(value)[:60]}")
            if key in ("out", "resume") and value is not None:
                value = Path(value)
            elif hints[key] is float:
                value = float(value)  # _fits checked the range
            fields[key] = value
        return cls(**fields)

    @classmethod
    def load(cls, path: Path) -> Config:
        """The valid Config in the file ``path`` (:meth:`from_json`, then :meth:`validate`);
        ConfigError naming the file otherwise."""
        path = Path(path)
        try:
            if path.stat().st_size > MAX_CONFIG_BYTES:
                raise ConfigError(f"{path}: {path.stat().st_size} bytes is not a config")
            text = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as e:
            raise ConfigError(f"{path}: cannot read: {e}") from None
        cfg = cls.from_json(text, str(path))
        try:
            return cfg.validate()
        except ConfigError as e:
            raise ConfigError(f"{path}: {e}") from None


def _fits(value: object, hint: object) -> bool:
    """Does the JSON value ``value`` fit the field type ``hint``?"""
    if typing.get_origin(hint) is Literal:
        return any(value == a and type(value) is type(a) for a in typing.get_args(hint))
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        return any(_fits(value, h) for h in typing.get_args(hint))
    if hint is type(None):
        return value is None
    if hint is Path or hint is str:
        return isinstance(value, str)
    if hint is bool:
        return isinstance(value, bool)
    if hint is int:  # as torch holds it: an int64
        return isinstance(value, int) and not isinstance(value, bool) and \
            -(2**63) <= value < 2**63
    if hint is float:
        return isinstance(value, float) or (
            isinstance(value, int) and not isinstance(value, bool) and abs(value) < 2**63)
    return False


def _describe(hint: object) -> str:
    if typing.get_origin(hint) is Literal:
        return "one of " + ", ".join(json.dumps(a) for a in typing.get_args(hint))
    args = [a for a in typing.get_args(hint) if a is not type(None)]
    if args:
        return _describe(args[0]) + " or null"
    return {int: "an integer (64-bit)", float: "a number", bool: "true or false", str: "a string",
            Path: "a path (a string)"}.get(hint, str(hint))


# Named presets: defaults per task; every field can still be overridden on the command line.
PRESETS: dict[str, Config] = {
    "rendezvous": Config(task="rendezvous"),
    # measured (docs/training.md): with every event treated as possibly necessary the agents
    # learn the paper's RMs (A2 and A3 without their back edges) and reach team success at
    # 8k-10k transitions; "shared" gives smaller RMs, equivalent on the env's traces only.
    "three-buttons": Config(task="three-buttons", necessary_events="all"),
    "rendezvous-10": Config(task="rendezvous-10", steps=300_000),
    # Large ThreeButtons maps: gamma near 1 (on 50x50 gamma 0.9 puts A1's values at yellow
    # near 0.9^70 ~ 6e-4, below the net's error), a replay as large as the budget (A1's rare
    # goal episodes left a 100k one too soon) and, on 50x50, --eps-restart (a late relearn
    # had reset Q with epsilon at its floor) and n-step QRM targets (5 on 25x25, 10 on
    # 50x50): with them learnt RMs reach team success 1.0 (50x50: first at 700k
    # transitions), where one-step QRM never did on 50x50 in 2M (docs/benchmarks.md).
    "three-buttons-25": Config(task="three-buttons-25", steps=500_000, max_steps=2_500,
                               eval_max_steps=2_500, eps_decay=200_000, gamma=0.95,
                               buffer_size=500_000, eval_every=10_000, n_step=5),
    "three-buttons-50": Config(task="three-buttons-50", steps=2_000_000, max_steps=5_000,
                               eval_max_steps=5_000, eps_decay=500_000, n_envs=32,
                               gamma=0.99, buffer_size=2_000_000, eval_every=20_000,
                               eps_restart=True, n_step=10),
    "rendezvous-25x2": Config(task="rendezvous-25x2", steps=300_000, n_envs=16, gamma=0.95,
                              max_steps=2_500, eval_max_steps=2_500, eps_decay=60_000,
                              eval_every=20_000),
    # measured: learnt RMs first reached team success at 240k transitions (docs/benchmarks.md)
    "rendezvous-25x4": Config(task="rendezvous-25x4", steps=400_000, n_envs=16, gamma=0.95,
                              max_steps=2_500, eval_max_steps=2_500, eps_decay=60_000,
                              eval_every=20_000),
    "rendezvous-25x10": Config(task="rendezvous-25x10", steps=600_000, n_envs=16, gamma=0.95,
                               max_steps=2_500, eval_max_steps=2_500, eps_decay=90_000,
                               eval_every=20_000),
    "demo": Config(task="rendezvous", steps=30_000, out=Path("runs/demo")),
}


def task_config(task: str, **fields: object) -> Config:
    """What ``--task NAME`` means: the task's preset where one is named ``task`` (otherwise
    the defaults), with ``fields`` replaced."""
    base = PRESETS.get(task)
    if base is None or base.task != task:
        base = Config(task=task)
    return dataclasses.replace(base, **fields)
