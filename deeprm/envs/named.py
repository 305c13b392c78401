"""The paper's maps by name, generated maps by pattern, and map files by path.

Named maps (shipped as package data in ``deeprm/envs/maps/``):

* ``three-buttons``: the original 10x10 ThreeButtons map;
* ``rendezvous``: the original 10x10 Rendezvous map with 2 agents (the paper's);
* ``rendezvous-10``: the same grid with the original code's 10 agents;
* ``rendezvous-3`` .. ``rendezvous-9``: the first N agents of ``rendezvous-10``.

Generated maps (``deeprm.envs.generate``): ``three-buttons-<size>[-s<seed>]`` and
``rendezvous-<size>x<agents>[-s<seed>][-w<percent of walls>]``, e.g. ``three-buttons-25``
or ``rendezvous-25x4``. Anything else is read as the path of a ``.map`` file.
"""

from __future__ import annotations

import dataclasses
from importlib import resources
from pathlib import Path

from deeprm.envs.generate import generated_map
from deeprm.envs.layout import GridMap
from deeprm.envs.mapfile import load_map, parse_map

_FILES: dict[str, str] = {
    "three-buttons": "three-buttons.map",
    "rendezvous": "rendezvous.map",
    "rendezvous-10": "rendezvous-10.map",
}
_PREFIXES = {f"rendezvous-{n}": ("rendezvous-10", n) for n in range(3, 10)}
NAMED_MAPS: tuple[str, ...] = ("three-buttons", "rendezvous", *_PREFIXES, "rendezvous-10")
GENERATED_PATTERNS: tuple[str, ...] = (
    "three-buttons-<size>[-s<seed>]",
    "rendezvous-<size>x<agents>[-s<seed>][-w<percent walls>]",
)


def map_names() -> list[str]:
    """The named maps, in listing order."""
    return list(NAMED_MAPS)


def _packaged(filename: str) -> GridMap:
    file = resources.files("deeprm.envs") / "maps" / filename
    return parse_map(file.read_text(encoding="utf-8"), name=Path(filename).stem, source=filename)


def get_map(name_or_path: str) -> GridMap:
    """A named map, a generated map (by its pattern name) or the map in a ``.map`` file.

    Raises ValueError for an unknown name (listing the named maps) or a missing file, and
    :class:`~deeprm.envs.mapfile.MapError` (a ValueError) for an invalid map file.
    """
    if name_or_path in _FILES:
        return _packaged(_FILES[name_or_path])
    if name_or_path in _PREFIXES:
        base, n = _PREFIXES[name_or_path]
        full = get_map(base)
        return dataclasses.replace(
            full, name=name_or_path, starts=full.starts[:n], goals=full.goals[:n]
        )
    generated = generated_map(name_or_path)
    if generated is not None:
        return generated
    path = Path(name_or_path)
    try:
        is_file = path.is_file()
    except (OSError, ValueError):  # a name too long for a path, a NUL in it...
        is_file = False
    if is_file:
        return load_map(path)
    if path.suffix == ".map" or "/" in name_or_path:
        raise ValueError(f"no such map file: {name_or_path[:200]}")
    raise ValueError(
        f"unknown map {name_or_path[:200]!r}: not a named map, a generated-map name or a map "
        "file. "
        f"Named maps: {', '.join(NAMED_MAPS)}. Generated: {', '.join(GENERATED_PATTERNS)}."
    )
