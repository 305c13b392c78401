"""Fuzzing every file loader: valid files, mutated at random (byte flips, insertions and
deletions, truncations, duplicated and swapped lines, swapped tokens, huge numbers, deep
nesting, invalid UTF-8), must load as a valid object or fail with the loader's own error,
whose one-line message names the file (and a line of it, where it gives one) - never another
exception, never a hang.

To fuzz one more loader, add a :class:`Loader` to ``LOADERS``: its name, its valid files
(``seeds``: file name and bytes), how to load a file (``load``: a path -> the object), its
error type, and optionally how to use what loaded (``use``: as its consumers do; anything it
raises is a failure too). Default run: ``EXAMPLES`` mutated files per loader; with ``-m
slow``, ``SLOW_EXAMPLES``. Both derandomized (the same inputs on every run and machine).
"""

from __future__ import annotations

import json
import re
import signal
import sys
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import pytest

pytest.importorskip("hypothesis", reason="the fuzz tests need hypothesis (pip install -e '.[dev]')")

from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from deeprm.config import Config, ConfigError
from deeprm.envs.mapfile import MapError, format_map, parse_map
from deeprm.envs.named import get_map
from deeprm.envs.play import SCRIPTS, ActionsError, load_actions
from deeprm.induction.traces import TraceError, TraceSet, misfits
from deeprm.presets import PRESETS
from deeprm.replay import ReplayError, frames, load_run, title
from deeprm.rm import RewardMachine, RMError, RMWarning, load, loads, to_json, to_text
from deeprm.rm.library import DATA_DIR, rendezvous_local, task_rms
from deeprm.scene import door_open

EXAMPLES = 100  # mutated files per loader in the default run
SLOW_EXAMPLES = 2000  # with -m slow
TIME_LIMIT = 10.0  # seconds one load (and use) may take: past it, a hang
MAPS = Path(__file__).resolve().parents[1] / "deeprm" / "envs" / "maps"


@dataclass(frozen=True)
class Loader:
    """One file loader under fuzzing (module docstring)."""

    name: str
    seeds: Callable[[], list[tuple[str, bytes]]]  # valid files: (file name, content)
    load: Callable[[Path], object]  # the file at the path -> the loaded object
    error: type[Exception]  # the loader's own error type
    use: Callable[[object, Path], None] = lambda obj, path: None  # as consumers would
    lines: bool = False  # whether every error names a line of the file


# -- the loaders ---------------------------------------------------------------------------
def _map_seeds() -> list[tuple[str, bytes]]:
    return [(p.name, p.read_bytes()) for p in sorted(MAPS.glob("*.map"))]


def _use_map(m: object, path: Path) -> None:
    assert parse_map(format_map(m), name=m.name) == m  # type: ignore[arg-type, attr-defined]


def _rm_text_seeds() -> list[tuple[str, bytes]]:
    glob, local = task_rms("three-buttons", 3)
    texts = [to_text(rm) for rm in (glob, *local, rendezvous_local(2, 0))]
    texts[1] = "# A1, with comments\n" + texts[1].replace("\nu0", "  # the edges\nu0", 1)
    return [(f"rm{i}.rm", text.encode()) for i, text in enumerate(texts)]


def _rm_json_seeds() -> list[tuple[str, bytes]]:
    files = sorted((DATA_DIR / "three-buttons").glob("*.json"))
    files += [DATA_DIR / "rendezvous-2" / "global.json"]
    return [(p.name, p.read_bytes()) for p in files]


def _rm_original_seeds() -> list[tuple[str, bytes]]:
    return [(p.name, p.read_bytes()) for p in sorted((DATA_DIR / "original-format").iterdir())]


def _use_rm(rm: object, path: Path) -> None:
    assert isinstance(rm, RewardMachine)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RMWarning)  # _load_rm has checked them
        assert loads(to_text(rm)) == rm and loads(to_json(rm)) == rm
    rm.accepts([set(rm.propositions)])


def _load_rm(path: Path) -> RewardMachine:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", RMWarning)
        rm = load(path)
    for w in caught:  # its warnings name the file too
        assert issubclass(w.category, RMWarning) and str(w.message).startswith(str(path))
    return rm


def _trace_seeds() -> list[tuple[str, bytes]]:
    ts = TraceSet()
    ts.add_goal([[], ["bg"], ["a3br"], ["a3lr"], ["a3br"], ["br"]])
    ts.add_goal([["bg"], ["a3br", "br"]])
    ts.add_incomplete([["bg"], ["a3lr"], [], ["a3lr"]])
    ts.add_incomplete([["a3br"]])
    return [("traces.jsonl", ts.dumps().encode()),
            ("goal.jsonl", ts.dumps(only=("goal",)).encode())]


def _use_traces(ts: object, path: Path) -> None:
    assert isinstance(ts, TraceSet)
    assert TraceSet.loads(ts.dumps()) == ts and len(ts) == len(list(ts))
    props = ts.observed or ("p",)
    rm = RewardMachine(props, ("u0", "uA"), "u0", "uA", ())
    assert misfits(rm, ts)[1] == []


def _episode(task: str, n_agents: int, n_steps: int) -> dict:
    rms = task_rms(task, n_agents)[1]
    positions = [[[min(t, 9), a] for a in range(n_agents)] for t in range(n_steps + 1)]
    return {"step": 400, "task": task, "success": False, "steps": n_steps,
            "positions": positions, "rm_states": [[0] * n_agents for _ in positions],
            "flags": [[t > 2, False, False] for t in range(n_steps + 1)],
            "flag_names": ["yellow", "green", "red"], "labels": [[] for _ in positions],
            "rms": [json.loads(to_json(rm)) for rm in rms]}


def _last_eval_seeds() -> list[tuple[str, bytes]]:
    return [("last_eval.json", json.dumps(_episode("three-buttons", 3, 6)).encode()),
            ("last_eval.json", json.dumps(_episode("rendezvous", 2, 4), indent=1).encode())]


def _load_last_eval(path: Path) -> object:
    run = path.parent / "run"
    run.mkdir(exist_ok=True)
    (run / "config.json").unlink(missing_ok=True)  # the task comes from the episode
    (run / "last_eval.json").write_bytes(path.read_bytes())
    try:
        return load_run(run)
    except ReplayError as err:  # about run/last_eval.json: reported as the file fuzzed
        raise ReplayError(str(err).replace(str(run / "last_eval.json"), str(path))) from None


def _use_last_eval(loaded: object, path: Path) -> None:
    m, episode = loaded  # type: ignore[misc]
    for t in frames(len(episode["positions"]) - 1, 1):
        title(episode, t)
        for colour in m.doors:
            door_open(episode, colour, t)


def _actions_seeds() -> list[tuple[str, bytes]]:
    return [(p.name, p.read_bytes()) for p in sorted(SCRIPTS.glob("*.actions"))]


def _load_actions(path: Path) -> list[list[int]]:
    return load_actions(path, 3 if path.name.startswith("three") else 2)


def _config_seeds() -> list[tuple[str, bytes]]:
    return [("config.json", Config().to_json().encode()),
            ("preset.json", PRESETS["three-buttons-50"].to_json().encode())]


def _use_config(cfg: object, path: Path) -> None:
    assert isinstance(cfg, Config)
    assert Config.from_json(cfg.to_json()) == cfg


LOADERS = [
    Loader("map", _map_seeds, lambda p: get_map(str(p)), MapError, _use_map),
    Loader("rm-text", _rm_text_seeds, _load_rm, RMError, _use_rm),
    Loader("rm-json", _rm_json_seeds, _load_rm, RMError, _use_rm),
    Loader("rm-original", _rm_original_seeds, _load_rm, RMError, _use_rm),
    Loader("traces", _trace_seeds, TraceSet.load, TraceError, _use_traces, lines=True),
    Loader("last_eval", _last_eval_seeds, _load_last_eval, ReplayError, _use_last_eval),
    Loader("actions", _actions_seeds, _load_actions, ActionsError),
    Loader("config.json", _config_seeds, Config.load, ConfigError, _use_config),
]


# -- mutations -----------------------------------------------------------------------------
TOKENS = [b"{", b"}", b"[", b"]", b"(", b")", b'"', b"'", b",", b":", b"\n", b"\r\n", b" ",
          b"\t", b"#", b"->", b"&", b"!", b"0", b"1", b"-1", b"2", b"99", b"null", b"true",
          b"1e999", b"NaN", b"-0.0", b"u0", b"uA", b"a2br", b"task:", b"goal 1:", b"start 3:",
          b"G", b"W", b"\\u0000", b"\\ud800", b"\xff", b"\xc3", b"\xe2\x80\xa8", b"\x0c",
          b"\x00", "\u00e9".encode(), "\u00b2".encode(), "\u0663".encode()]
HUGE = [b"9" * 20, b"1" + b"0" * 400, b"7" * 4301, b"1" * 20_000, b"1e400", b"-1e999",
        b"0." + b"0" * 5000 + b"1"]
DEPTHS = [10, 200, 999, 5000, 100_000]
_TOKEN = re.compile(rb"[A-Za-z0-9_.\-]+|\"[^\"\n]*\"")
_NUMBER = re.compile(rb"-?[0-9]+(\.[0-9]+)?")


def _at(draw: Callable, data: bytes, end: bool = True) -> int:
    return draw(st.integers(0, len(data) if end else max(0, len(data) - 1)))


def _flip(draw: Callable, data: bytes) -> bytes:
    if not data:
        return data
    i = _at(draw, data, end=False)
    return data[:i] + bytes([data[i] ^ draw(st.integers(1, 255))]) + data[i + 1:]


def _insert(draw: Callable, data: bytes) -> bytes:
    piece = draw(st.sampled_from(TOKENS) | st.binary(min_size=1, max_size=6))
    i = _at(draw, data)
    return data[:i] + piece * draw(st.sampled_from([1, 1, 2, 3])) + data[i:]


def _delete(draw: Callable, data: bytes) -> bytes:
    i = _at(draw, data)
    return data[:i] + data[i + draw(st.integers(1, 40)):]


def _truncate(draw: Callable, data: bytes) -> bytes:
    return data[:_at(draw, data)]


def _lines(data: bytes) -> list[bytes]:
    return data.split(b"\n")


def _duplicate_line(draw: Callable, data: bytes) -> bytes:
    lines = _lines(data)
    i = draw(st.integers(0, len(lines) - 1))
    return b"\n".join(lines[:i + 1] + [lines[i]] * draw(st.integers(1, 3)) + lines[i + 1:])


def _swap_lines(draw: Callable, data: bytes) -> bytes:
    lines = _lines(data)
    i, j = draw(st.integers(0, len(lines) - 1)), draw(st.integers(0, len(lines) - 1))
    lines[i], lines[j] = lines[j], lines[i]
    return b"\n".join(lines)


def _swap_tokens(draw: Callable, data: bytes) -> bytes:
    spans = [m.span() for m in _TOKEN.finditer(data)]
    if len(spans) < 2:
        return data
    a, b = sorted(draw(st.lists(st.sampled_from(spans), min_size=2, max_size=2, unique=True)))
    if a[1] > b[0]:
        return data
    return (data[:a[0]] + data[b[0]:b[1]] + data[a[1]:b[0]] + data[a[0]:a[1]]
            + data[b[1]:])


def _huge_number(draw: Callable, data: bytes) -> bytes:
    spans = [m.span() for m in _NUMBER.finditer(data)]
    huge = draw(st.sampled_from(HUGE))
    if not spans:
        i = _at(draw, data)
        return data[:i] + huge + data[i:]
    start, end = draw(st.sampled_from(spans))
    return data[:start] + huge + data[end:]


def _deep(draw: Callable, data: bytes) -> bytes:
    n = draw(st.sampled_from(DEPTHS))
    opening, closing = draw(st.sampled_from([(b"[", b"]"), (b"{\"a\": ", b"}"), (b"(", b")")]))
    i = _at(draw, data)
    tail = closing * n if draw(st.booleans()) else b""
    return data[:i] + opening * n + tail + data[i:]


def _bad_utf8(draw: Callable, data: bytes) -> bytes:
    piece = draw(st.sampled_from([b"\xff", b"\xfe\xff", b"\xc3", b"\xe2\x80", b"\xed\xa0\x80",
                                  b"\xf8\x88\x80\x80\x80", b"\x80"]))
    i = _at(draw, data)
    return data[:i] + piece + data[i:]


def _rename(draw: Callable, data: bytes) -> bytes:
    spans = [m.span() for m in _TOKEN.finditer(data)]
    if not spans:
        return data
    start, end = draw(st.sampled_from(spans))
    name = draw(st.text(max_size=8)).encode("utf-8", "surrogatepass")
    return data[:start] + name + data[end:]


MUTATIONS = [_flip, _insert, _delete, _truncate, _duplicate_line, _swap_lines, _swap_tokens,
             _huge_number, _deep, _bad_utf8, _rename]


@st.composite
def mutated(draw: Callable, seeds: list[tuple[str, bytes]]) -> tuple[str, bytes]:
    """A valid file of ``seeds`` after one to four random mutations."""
    name, data = draw(st.sampled_from(seeds))
    for _ in range(draw(st.integers(1, 4))):
        data = draw(st.sampled_from(MUTATIONS))(draw, data)
    return name, data


# -- the property --------------------------------------------------------------------------
class Hang(Exception):
    """A load that ran past TIME_LIMIT."""


def _alarm(signum: int, frame: object) -> None:
    raise Hang(f"a load ran past {TIME_LIMIT} s")


@cache
def _seeds(loader: Loader) -> list[tuple[str, bytes]]:
    return loader.seeds()


def check(loader: Loader, folder: Path, name: str, data: bytes) -> None:
    """Load ``data`` as the file ``folder/name``: a valid object, or the loader's own error
    naming the file (and a line of it, if any, that exists); within TIME_LIMIT."""
    path = folder / name
    path.write_bytes(data)
    old = signal.signal(signal.SIGALRM, _alarm)
    signal.setitimer(signal.ITIMER_REAL, TIME_LIMIT)
    try:
        try:
            obj = loader.load(path)
        except loader.error as err:
            message = str(err)
            event("the loader's error")
            assert message.startswith(f"{path}"), f"the error names no file: {message[:300]}"
            assert "\n" not in message, f"a message of several lines: {message[:300]}"
            line = re.match(rf"{re.escape(str(path))}:(\d+)", message)
            assert line or not loader.lines, f"the error names no line: {message[:300]}"
            if line:  # lines end at \n, \r\n or \r (text_lines)
                n = data.replace(b"\r\n", b"\n").replace(b"\r", b"\n").count(b"\n") + 1
                assert 1 <= int(line[1]) <= n, message[:300]
            return
        event("loaded")
        loader.use(obj, path)
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def _fuzz(loader: Loader, examples: int, folder: Path) -> Callable[[], None]:
    @settings(max_examples=examples, derandomize=True, database=None, deadline=None,
              suppress_health_check=list(HealthCheck), print_blob=True)
    @given(mutated(_seeds(loader)))
    def run(case: tuple[str, bytes]) -> None:
        check(loader, folder, *case)

    return run


NAMES = [loader.name for loader in LOADERS]
pytestmark = pytest.mark.skipif(not hasattr(signal, "setitimer"), reason="needs SIGALRM")


@pytest.mark.parametrize("loader", LOADERS, ids=NAMES)
def test_the_seeds_are_valid(loader: Loader, tmp_path: Path) -> None:
    for name, data in _seeds(loader):
        path = tmp_path / name
        path.write_bytes(data)
        loader.use(loader.load(path), path)


@pytest.mark.parametrize("loader", LOADERS, ids=NAMES)
def test_mutated_files_load_or_give_the_loaders_own_error(loader: Loader, tmp_path_factory):
    _fuzz(loader, EXAMPLES, tmp_path_factory.mktemp(loader.name))()


@pytest.mark.slow
@pytest.mark.parametrize("loader", LOADERS, ids=NAMES)
def test_many_mutated_files_load_or_give_the_loaders_own_error(loader: Loader,
                                                                tmp_path_factory):
    _fuzz(loader, SLOW_EXAMPLES, tmp_path_factory.mktemp(loader.name))()


if __name__ == "__main__":  # python tests/test_fuzz.py LOADER N: N examples of one loader
    import tempfile

    chosen = {loader.name: loader for loader in LOADERS}[sys.argv[1]]
    with tempfile.TemporaryDirectory() as tmp:
        _fuzz(chosen, int(sys.argv[2]), Path(tmp))()
