"""Train a team with reward machines: ``python train.py --task rendezvous --rm learnt``.

    python train.py --task rendezvous --rm learnt --seed 0 --steps 100000 --out DIR
    python train.py --preset three-buttons --rm provided --agent tabular
    python train.py --resume DIR          # continue a killed run to the same result
    python train.py --resume DIR --steps N  # ... or continue a run to N steps
    python train.py --help                # every option (deeprm/config.py)

``--preset NAME`` (first) picks a named Config from ``deeprm.presets.PRESETS``
(``three-buttons``, ``rendezvous``, ``rendezvous-10``, larger generated maps, ``demo``);
the other flags override its fields. Without it, ``--task NAME`` starts from NAME's preset
where there is one (e.g. ``--task three-buttons-50`` gets that map's budget and episode
cap). ``--steps`` counts env transitions per agent.
"""

from __future__ import annotations

import sys

import tyro

from deeprm.config import Config
from deeprm.presets import PRESETS, preset_summary, task_config


def parse(argv: list[str]) -> Config:
    """Config from the command line: an optional ``--preset NAME`` (else the preset of the
    ``--task``, if it has one), then tyro flags, through tyro's
    ``overridable_config_cli`` (the preset is its subcommand; ``default`` for none)."""
    args, name = list(argv), "default"
    if "--preset" in args:
        k = args.index("--preset")
        if k + 1 >= len(args) or args[k + 1] not in PRESETS:
            raise SystemExit(f"--preset needs one of: {', '.join(PRESETS)}")
        name = args[k + 1]
        del args[k:k + 2]
    elif (task := _flag(args, "--task")) is not None and task_config(task) in PRESETS.values():
        name = next(k for k, cfg in PRESETS.items() if cfg == task_config(task))
    configs = {"default": (__doc__, Config()),
               **{k: (preset_summary(cfg), cfg) for k, cfg in PRESETS.items()}}
    return tyro.extras.overridable_config_cli(configs, prog="train.py", args=[name, *args],
                                              description=__doc__)


def _flag(args: list[str], name: str) -> str | None:
    """The value of ``name`` in ``args`` (``name VALUE`` or ``name=VALUE``; the last wins)."""
    value = None
    for k, arg in enumerate(args):
        if arg == name and k + 1 < len(args):
            value = args[k + 1]
        elif arg.startswith(name + "="):
            value = arg.split("=", 1)[1]
    return value


def given_fields(argv: list[str]) -> frozenset[str]:
    """The Config fields that ``argv`` sets (``--name V``, ``--name=V``, ``--no-name``)."""

    names = set(Config.section_of())
    out = set()
    for arg in argv:
        if not arg.startswith("--"):
            continue
        name = arg[2:].split("=", 1)[0].replace("-", "_")
        if name not in names and name.startswith("no_"):
            name = name[3:]
        if name in names:
            out.add(name)
    return frozenset(out)


def main(cfg: Config, given: frozenset[str] = frozenset()) -> int:
    """Check ``cfg``, take its run directory and train; 2 on bad input (one line on stderr).
    ``given``: the fields named on the command line (a resumed run takes only a few)."""
    from deeprm.training import rundir

    try:
        prepared = rundir.prepare(cfg, given)  # bad input fails here, before torch loads
    except (ValueError, OSError) as err:
        print(f"train.py: error: {err}", file=sys.stderr)
        return 2
    try:
        from deeprm.training.run import train

        train(prepared.cfg, prepared)
    except BaseException as err:
        if not prepared.resuming and not (prepared.dir / "checkpoint.pt").exists():
            rundir.abandon(prepared)  # a failed start leaves no half-made run behind
        if isinstance(err, (ValueError, FileExistsError, FileNotFoundError)):
            print(f"train.py: error: {err}", file=sys.stderr)
            return 2
        raise
    return 0


if __name__ == "__main__":
    argv = sys.argv[1:]
    sys.exit(main(parse(argv), given_fields(argv)))
