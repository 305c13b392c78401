"""Run configuration: frozen dataclasses in sections, named presets, parsed by ``train.py``
with tyro.

A :class:`Config` holds the task, the RM mode and the agent kind, and one section per
component: ``env`` (:class:`EnvConfig`), ``learner`` (:class:`LearnerConfig`),
``induction`` (:class:`InductionConfig`), ``evaluation`` (:class:`EvalConfig`) and ``run``
(:class:`RunConfig`). Every setting keeps one flat name, unique across sections: the
command line's flag (``--n-envs``, tyro's ``OmitArgPrefixes``), the experiment runner's
``--set n_envs=8``, :meth:`Config.make` and :meth:`Config.replace` all use it;
``config.json`` is nested by section (a flat file of an older run is read too).

``--steps`` counts environment transitions *per agent* (the paper's x-axis): each training
iteration steps every agent's batch of ``n_envs`` isolated envs once, so an iteration is
``n_envs`` transitions per agent.
"""

from __future__ import annotations

import dataclasses
import json
import math
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal

import tyro

from deeprm.jsonfields import convert, describe, fits

RM_MODES = ("learnt", "provided", "none", "global")
MAX_CONFIG_BYTES = 1 << 20  # a config.json is a few KiB: more is not one


class ConfigError(ValueError):
    """An impossible setting, or a config file that is not a Config (names file and field)."""


@dataclass(frozen=True)
class EnvConfig:
    """The isolated training envs (deeprm/envs)."""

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


@dataclass(frozen=True)
class LearnerConfig:
    """The Q-learners: deep QRM (DQN over RM-state heads) and tabular QRM."""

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
    compile: Literal["auto", "on", "off"] = "auto"
    """torch.compile the deep learner's loss, forward and backward (faster per step, after
    seconds of compiling: docs/benchmarks.md): auto: for runs of at least 200k
    agent-iterations (steps / n_envs x agents), where it pays; it falls back to eager
    when compiling fails."""
    gradient_steps: int = 1
    """Gradient steps per training iteration (an iteration adds n_envs transitions per
    agent): the update-to-data ratio is gradient_steps / n_envs. More buys sample
    efficiency with wall-clock."""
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
    shaping: bool = False
    """Potential-based reward shaping from the RM (Camacho et al. 2019; Toro Icarte et al.
    2022; beyond the paper): relabelled rewards r + gamma Phi(u') - Phi(u), Phi by value
    iteration over the RM (deeprm/rm/potential.py), recomputed on every relearn; the
    optimal policies are unchanged."""
    shaping_potential: Literal["value", "progress"] = "value"
    """--shaping's potential: value (Phi by value iteration, which shapes a step towards uA
    to about 0 and charges the time spent in u) or progress (Phi(u) = -edges from u to uA:
    about +1 for each RM edge towards uA, -1 away from it)."""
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
    alpha: float = 0.8
    """Step size of the tabular Q-updates."""
    beta: float = 50.0
    """Boltzmann inverse temperature of the tabular agent's exploration."""


@dataclass(frozen=True)
class InductionConfig:
    """LearnRM: the inducer's budget and the examples it learns from."""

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


@dataclass(frozen=True)
class EvalConfig:
    """Team evaluations: all agents greedy, acting together."""

    eval_every: int = 2_000
    """Transitions per agent between team evaluations."""
    eval_episodes: int = 10
    """Team episodes per evaluation (greedy actions, the agents acting together)."""
    eval_max_steps: int = 1_000
    """Step cap of an evaluation episode."""


@dataclass(frozen=True)
class RunConfig:
    """The run: its budget, seed, directory, device and outputs."""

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


@dataclass(frozen=True)
class Config:
    """Multi-agent QRM with reward machines learnt from traces (the paper's Algorithm 1)."""

    task: str = "rendezvous"
    """Map: a named map (three-buttons, rendezvous, rendezvous-3..10), a generated map
    (three-buttons-<size>, rendezvous-<size>x<agents>) or a .map file."""
    rm: Literal["learnt", "provided", "none", "global"] = "learnt"
    """learnt: Algorithm 1; provided: the paper's hand-made local RMs; none: no RM structure
    (the RM u0 -done-> uA); global: learn one RM from team traces, project it."""
    agent: Literal["deep", "tabular"] = "deep"
    """deep: DQN with RM-state heads; tabular: exact Q-tables over (cell, u), small maps."""
    env: Annotated[EnvConfig, tyro.conf.OmitArgPrefixes] = field(default_factory=EnvConfig)
    """The isolated training envs."""
    learner: Annotated[LearnerConfig, tyro.conf.OmitArgPrefixes] = field(
        default_factory=LearnerConfig)
    """Deep and tabular QRM."""
    induction: Annotated[InductionConfig, tyro.conf.OmitArgPrefixes] = field(
        default_factory=InductionConfig)
    """RM induction."""
    evaluation: Annotated[EvalConfig, tyro.conf.OmitArgPrefixes] = field(
        default_factory=EvalConfig)
    """Team evaluations."""
    run: Annotated[RunConfig, tyro.conf.OmitArgPrefixes] = field(default_factory=RunConfig)
    """The run itself."""

    # -- flat names ---------------------------------------------------------------------------
    @classmethod
    def section_of(cls) -> dict[str, str | None]:
        """Every setting's flat name -> its section (None: a field of Config itself)."""
        return _SECTION_OF

    @classmethod
    def make(cls, **settings: Any) -> Config:
        """A Config from flat settings (``Config.make(task="three-buttons", n_envs=8)``)."""
        return cls().replace(**settings)

    def replace(self, **settings: Any) -> Config:
        """This Config with flat settings replaced (ConfigError for an unknown name)."""
        top: dict[str, Any] = {}
        nested: dict[str, dict[str, Any]] = {}
        for name, value in settings.items():
            if name not in _SECTION_OF:
                raise ConfigError(f"unknown setting {name!r}")
            section = _SECTION_OF[name]
            if section is None:
                top[name] = value
            else:
                nested.setdefault(section, {})[name] = value
        for section, values in nested.items():
            top[section] = dataclasses.replace(getattr(self, section), **values)
        return dataclasses.replace(self, **top)

    def flat(self) -> dict[str, Any]:
        """Every setting by its flat name."""
        return {name: getattr(self, name) if section is None
                else getattr(getattr(self, section), name)
                for name, section in _SECTION_OF.items()}

    # -- checks -------------------------------------------------------------------------------
    def validate(self) -> Config:
        """Raise ConfigError naming the first impossible setting; returns self."""
        flat = self.flat()
        positive = ("steps", "n_envs", "max_steps", "hidden", "embed", "batch_size",
                    "buffer_size", "target_update", "eval_every", "eval_episodes",
                    "eval_max_steps", "threads", "max_rm_states", "global_episodes", "n_step",
                    "gradient_steps")
        for name in positive:
            if flat[name] < 1:
                raise ConfigError(f"--{name.replace('_', '-')} must be >= 1, got {flat[name]}")
        checks = [
            (0 < flat["gamma"] < 1, "--gamma must be in (0, 1)"),
            (flat["lr"] > 0, "--lr must be positive"),
            (0 <= flat["tau"] < 1, "--tau must be in [0, 1)"),
            (0 <= flat["eps_end"] <= flat["eps_start"] <= 1,
             "need 0 <= --eps-end <= --eps-start <= 1"),
            (0 < flat["alpha"] <= 1, "--alpha must be in (0, 1]"),
            (0 <= flat["sync_prob"] <= 1, "--sync-prob must be in [0, 1]"),
            (0 <= flat["slip"] < 1, "--slip must be in [0, 1)"),
            (flat["induction_timeout"] > 0, "--induction-timeout must be positive"),
            (flat["checkpoint_minutes"] >= 0, "--checkpoint-minutes must be >= 0"),
            (flat["max_rm_states"] >= 2, "--max-rm-states must be >= 2"),
            (0 <= flat["advantage"] < 1, "--advantage must be in [0, 1)"),
            (flat["n_step"] == 1 or self.agent == "deep",
             "--n-step > 1 needs --agent deep (the tabular agent updates online)"),
        ]
        # inf: induction_timeout and checkpoint_minutes mean "never"; nan means nothing
        for name, value in flat.items():
            if isinstance(value, float) and (math.isnan(value) or (
                    math.isinf(value) and name not in ("induction_timeout",
                                                       "checkpoint_minutes"))):
                checks.insert(0, (False, f"--{name.replace('_', '-')} must be a finite "
                                         f"number, got {value}"))
        for ok, message in checks:
            if not ok:
                raise ConfigError(message)
        if flat["device"] == "cuda":
            import torch

            if not torch.cuda.is_available():
                raise ConfigError(f"--device cuda: no CUDA device here (torch {torch.__version__}"
                                 f"{'' if torch.version.cuda else ', a CPU-only build'}); "
                                 "use --device cpu")
        return self

    def run_dir(self) -> Path:
        if self.run.out is not None:
            return Path(self.run.out)
        return Path("runs") / f"{self.task}-{self.rm}-{self.agent}-s{self.run.seed}"

    # -- config.json --------------------------------------------------------------------------
    def to_json(self) -> str:
        """The config as JSON, nested by section."""
        def plain(obj: object) -> object:
            return {k: plain(v) for k, v in obj.items()} if isinstance(obj, dict) else \
                str(obj) if isinstance(obj, Path) else obj

        return json.dumps(plain(dataclasses.asdict(self)), indent=2, sort_keys=True)

    @classmethod
    def from_json(cls, text: str, source: str = "<config>") -> Config:
        """A Config from ``to_json``'s text (or a flat file of an older run); ConfigError
        naming ``source`` and the setting for anything else (not JSON, not an object, an
        unknown setting, a value of the wrong type). Missing settings take their defaults."""
        try:
            data = json.loads(text)
        except json.JSONDecodeError as e:
            raise ConfigError(f"{source}:{e.lineno}: not valid JSON: {e.msg}") from None
        except (ValueError, RecursionError) as e:  # huge integers, deep nesting
            raise ConfigError(f"{source}: not a config: {str(e)[:100]}") from None
        if not isinstance(data, dict):
            raise ConfigError(f"{source}: expected a JSON object of settings, "
                              f"got {type(data).__name__}")
        flat: dict[str, Any] = {}
        for key, value in data.items():
            if key in _SECTIONS:
                if not isinstance(value, dict):
                    raise ConfigError(f"{source}: {key!r} must be an object of settings")
                for name, inner in value.items():
                    if _SECTION_OF.get(name) != key:
                        raise ConfigError(f"{source}: unknown setting {key}.{name}")
                    if name in flat:
                        raise ConfigError(f"{source}: {name!r} is given twice")
                    flat[name] = inner
            elif key in _SECTION_OF:
                if key in flat:
                    raise ConfigError(f"{source}: {key!r} is given twice")
                flat[key] = value
            else:
                raise ConfigError(f"{source}: unknown setting {key!r}")
        for name, value in flat.items():
            hint = _HINTS[name]
            if not fits(value, hint):
                raise ConfigError(f"{source}: {name!r} must be {describe(hint)}, "
                                  f"got {json.dumps(value)[:60]}")
            flat[name] = convert(value, hint)
        return cls.make(**flat)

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


_SECTIONS = {"env": EnvConfig, "learner": LearnerConfig, "induction": InductionConfig,
             "evaluation": EvalConfig, "run": RunConfig}
_SECTION_OF: dict[str, str | None] = {
    **{f.name: None for f in dataclasses.fields(Config) if f.name not in _SECTIONS},
    **{f.name: key for key, cls in _SECTIONS.items() for f in dataclasses.fields(cls)}}
_HINTS: dict[str, object] = {
    **{k: v for k, v in typing.get_type_hints(Config).items() if k not in _SECTIONS},
    **{k: v for cls in _SECTIONS.values() for k, v in typing.get_type_hints(cls).items()}}
