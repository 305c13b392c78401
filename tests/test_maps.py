"""The map format, the named maps (checked against the spec) and the text rendering."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
from pathlib import Path

import pytest

from deeprm.envs.generate import check_solvable
from deeprm.envs.mapfile import MapError, format_map, load_map, parse_map
from deeprm.envs.named import NAMED_MAPS, get_map, map_names
from deeprm.envs.render import draw_map

ROOT = Path(__file__).resolve().parents[1]

# The spec's ThreeButtons picture (shared/spec/environments.md), "row k" prefixes removed.
SPEC_THREE_BUTTONS = """\
1 . Y # . 2 . # 3 .
. . . # . . . # . .
. . . # y y y # e e
. . . # y y y # e e
. . . # . . . # . .
. . . # . . E . . .
. . . # . . . . . R
. . . # # # # # # #
. . . . . r r r r G
. . . . . r r r r .
"""
RENDEZVOUS_STARTS = ((0, 0), (0, 3), (2, 0), (0, 8), (9, 0), (4, 0), (7, 0), (4, 9), (9, 6), (6, 9))
RENDEZVOUS_GOALS = ((9, 7), (7, 9), (2, 9), (9, 9), (0, 9), (7, 0), (4, 0), (5, 0), (6, 9), (8, 0))


def test_three_buttons_matches_spec() -> None:
    m = get_map("three-buttons")
    assert (m.name, m.task, m.height, m.width) == ("three-buttons", "three-buttons", 10, 10)
    walls = {(r, 3) for r in range(8)} | {(7, c) for c in range(3, 10)} | {(r, 7) for r in range(5)}
    picture = {
        (r, c)
        for r, row in enumerate(SPEC_THREE_BUTTONS.splitlines())
        for c, ch in enumerate(row.split())
        if ch == "#"
    }
    assert walls == picture and len(walls) == 19
    assert m.walls == walls
    assert m.doors == {
        "yellow": {(2, 4), (2, 5), (2, 6), (3, 4), (3, 5), (3, 6)},
        "green": {(2, 8), (2, 9), (3, 8), (3, 9)},
        "red": {(8, 5), (8, 6), (8, 7), (8, 8), (9, 5), (9, 6), (9, 7), (9, 8)},
    }
    assert m.buttons == {"yellow": (0, 2), "green": (5, 6), "red": (6, 9)}
    assert m.goal == (8, 9)
    assert m.starts == ((0, 0), (0, 5), (0, 8))
    assert m.rendezvous is None and m.goals == ()
    assert format_map(m).split("\n")[2:-1] == SPEC_THREE_BUTTONS.splitlines()


@pytest.mark.parametrize("n", range(2, 11))
def test_rendezvous_maps_match_spec(n: int) -> None:
    m = get_map("rendezvous" if n == 2 else f"rendezvous-{n}")
    assert (m.task, m.height, m.width, m.rendezvous) == ("rendezvous", 10, 10, (3, 4))
    assert m.walls == frozenset()
    assert m.starts == RENDEZVOUS_STARTS[:n]
    assert m.goals == RENDEZVOUS_GOALS[:n]
    assert m.buttons == {} and m.doors == {} and m.goal is None
    assert m.name == ("rendezvous" if n == 2 else f"rendezvous-{n}")


@pytest.mark.parametrize("name", NAMED_MAPS)
def test_named_maps_are_solvable_and_round_trip(name: str) -> None:
    m = get_map(name)
    check_solvable(m)
    assert parse_map(format_map(m)) == m


def test_map_names_and_lookup_errors(tmp_path) -> None:
    assert map_names() == list(NAMED_MAPS)
    assert {"three-buttons", "rendezvous", "rendezvous-3", "rendezvous-10"} <= set(NAMED_MAPS)
    with pytest.raises(ValueError, match="Named maps: three-buttons, rendezvous, rendezvous-3"):
        get_map("four-buttons")
    with pytest.raises(ValueError, match="no such map file"):
        get_map(str(tmp_path / "missing.map"))
    path = tmp_path / "mine.map"
    path.write_text("task: rendezvous\n1 W\n. .\ngoal 1: 1,1\n")
    m = get_map(str(path))
    assert (m.name, m.starts, m.rendezvous, m.goals) == ("mine", ((0, 0),), (0, 1), ((1, 1),))
    assert load_map(path) == m
    path.write_text("task: rendezvous\n1 W\n. .\n")
    with pytest.raises(MapError) as err:
        load_map(path)
    assert str(err.value).startswith(f"{path}: missing goal for agent 1")


def test_format_uses_start_lines_where_needed() -> None:
    m = get_map("three-buttons")
    moved = dataclasses.replace(m, starts=((0, 2), (2, 4), (0, 8)))  # on a button, on a door
    text = format_map(moved)
    assert "start 1: 0,2\nstart 2: 2,4\n" in text and "3 ." in text
    assert parse_map(text) == moved
    ten = get_map("rendezvous-10")
    assert "start 10: 6,9\n" in format_map(ten)
    assert parse_map(format_map(ten), name="other").name == "rendezvous-10"  # name: line wins
    with pytest.raises(ValueError, match="cannot be written"):
        format_map(dataclasses.replace(m, name="a # b"))


def test_comments_keys_and_wall_rows() -> None:
    text = "# a comment\n  # indented comment\n#\n# .\n. W\nname: tiny  # trailing\n"
    m = parse_map(text + "task: rendezvous\nstart 1: 1,0\ngoal 1: 0,1\n")
    assert m.name == "tiny" and m.walls == {(0, 0)} and m.starts == ((1, 0),)


TB = ["task: three-buttons", *SPEC_THREE_BUTTONS.splitlines()]  # grid row k is line k + 2
RV = ["task: rendezvous", "1 . . 2", ". . . .", ". W . .", ". . . .", "goal 1: 3,3", "goal 2: 3,0"]


def edit(lines: list[str], line: int, new: str | None = None, extra: tuple[str, ...] = ()) -> str:
    """``lines`` with 1-based ``line`` replaced by ``new`` (dropped if None), plus ``extra``."""
    out = list(lines)
    if new is None:
        del out[line - 1]
    else:
        out[line - 1] = new
    return "\n".join([*out, *extra]) + "\n"


def plus(lines: list[str], *extra: str) -> str:
    """``lines`` followed by ``extra`` lines."""
    return "\n".join([*lines, *extra]) + "\n"


def cells(row: str, **changes: str) -> str:
    """A grid row with cells changed, e.g. ``cells(row, c3="x")``."""
    out = row.split(" ")
    for key, ch in changes.items():
        out[int(key[1:])] = ch
    return " ".join(out)


BAD_MAPS = {
    "unknown char": (edit(TB, 6, cells(TB[5], c4="x")), 6, 9, "unknown character 'x'; allowed: ."),
    "ragged": (edit(TB, 6, ". . . # . . . # ."), 6, 1, "row 4 has 9 cells, expected 10"),
    "missing task": (edit(TB, 1), None, None, "missing 'task:' line"),
    "unknown task": (edit(TB, 1, "task: four-buttons"), 1, 1, "unknown task 'four-buttons'"),
    "second task": (plus(TB, "task: rendezvous"), 12, 1, "second 'task:' line"),
    "bad line": (edit(TB, 1, "task three-buttons"), 1, 1, "bad line 'task three-buttons'"),
    "unknown key": (plus(TB, "size: 10"), 12, 1, "unknown key 'size'"),
    "bad start": (plus(TB, "start 1: 1;2"), 12, 1, "bad 'start' line"),
    "gap in grid": ("\n".join([*TB[:4], "", *TB[4:]]), 6, 1, "one contiguous block"),
    "too small": ("task: rendezvous\n1 W\n", 2, 1, "map is 1x2"),
    "too large": ("task: rendezvous\n1 W" + " ." * 63 + "\n." + " ." * 64 + "\ngoal 1: 1,0\n", 2, 1,
                  "map is 2x65; sizes from 2x2 to 64x64"),
    "start gap": (edit(TB, 2, cells(TB[1], c5="4")), None, None, "missing start for agent 2"),
    "duplicate start": (edit(TB, 11, cells(TB[10], c0="1")), 11, 1, "duplicate start for agent 1"),
    "duplicate start line": (plus(TB, "start 2: 9,0"), 12, 1, "duplicate start"),
    "start off grid": (edit(TB, 2, cells(TB[1], c0="."), ("start 1: 10,0",)), 12, 1,
                       "start of agent 1 at (10, 0) is outside the 10x10 grid"),
    "start on wall": (edit(TB, 2, cells(TB[1], c0="."), ("start 1: 0,3",)), 12, 1, "on a wall"),
    "four agents": (edit(TB, 11, cells(TB[10], c0="4")), 11, 1, "exactly 3 agents, got 4"),
    "two agents": (edit(TB, 2, cells(TB[1], c8=".")), None, None, "exactly 3 agents, got 2"),
    "missing G": (edit(TB, 10, cells(TB[9], c9=".")), None, None, "missing goal"),
    "second G": (edit(TB, 11, cells(TB[10], c9="G")), 11, 19, "second goal 'G'"),
    "goal line in TB": (plus(TB, "goal 1: 9,9"), 12, 1, "'goal K:' lines are for"),
    "door without button": (edit(TB, 2, cells(TB[1], c2=".")), 4, 9, "yellow door 'y' has no"),
    "button without door": ("\n".join([TB[0], *(t.replace("e", ".") for t in TB[1:])]), 7, 13,
                            "green button 'E' has no door tiles 'e'"),
    "second button": (edit(TB, 2, cells(TB[1], c1="Y")), 2, 5, "second yellow button"),
    "W in TB": (edit(TB, 11, cells(TB[10], c0="W")), 11, 1, "'W' is a rendezvous cell"),
    "no W": (edit(RV, 4, ". . . ."), None, None, "needs a rendezvous cell 'W'"),
    "two W": (edit(RV, 5, ". . . W"), 5, 7, "two rendezvous cells 'W'"),
    "G in RV": (edit(RV, 3, ". G . ."), 3, 3, "'G' is a three-buttons cell"),
    "missing goal line": (edit(RV, 7), None, None, "missing goal for agent 2"),
    "goal off grid": (edit(RV, 7, "goal 2: 4,0"), 7, 1, "goal of agent 2 at (4, 0) is outside"),
    "goal on wall": (edit(RV, 5, "# . . ."), 7, 1, "goal of agent 2 at (3, 0) is on a wall"),
    "goal of no agent": (plus(RV, "goal 3: 0,1"), 8, 1, "goal for agent 3, but"),
    "21 agents": ("task: rendezvous\n" + ". " * 9 + "W\n" + ". " * 9 + ".\n"
                  + "".join(f"start {k}: 1,{k % 10}\ngoal {k}: 0,0\n" for k in range(1, 22)), 44, 1,
                  "at most 20 agents, got 21"),
}


@pytest.mark.parametrize("case", BAD_MAPS)
def test_bad_maps(case: str) -> None:
    text, line, col, problem = BAD_MAPS[case]
    with pytest.raises(MapError) as err:
        parse_map(text, source="bad.map")
    e = err.value
    assert (e.source, e.line, e.col) == ("bad.map", line, col), str(e)
    assert problem in e.problem, str(e)
    where = "bad.map" + (f":{line}:{col}" if line else "")
    assert str(e) == f"{where}: {e.problem}"


def test_good_variants_of_the_bad_maps_parse() -> None:
    """The bases of BAD_MAPS are valid, so each error above comes from its one edit."""
    expected = dataclasses.replace(get_map("three-buttons"), name="<string>")
    assert parse_map("\n".join(TB)) == expected
    m = parse_map("\n".join(RV), name="rv")
    assert (m.name, m.starts, m.rendezvous) == ("rv", ((0, 0), (0, 3)), (2, 1))
    assert m.goals == ((3, 3), (3, 0))


UNREACHABLE = {  # (text, line, col, problem): each a valid map but for one leg no one walks
    "G walled in": (edit(edit(TB, 10, cells(TB[9], c8="#")).splitlines(), 11,
                         cells(TB[10], c9="#")), 10, 19,
                    "A1 cannot reach the goal G (8, 9) from the yellow button (0, 2)"),
    "yellow behind A1's red door": (
        edit(edit(TB, 2, cells(TB[1], c1="r")).splitlines(), 3, cells(TB[2], c0="r", c1="r")),
        2, 5, "A1 cannot reach the yellow button (0, 2) from its start (0, 0) with its door "
              "closed"),
    "red cut off from green": (
        edit(edit(TB, 7, cells(TB[6], c9="#")).splitlines(), 8, cells(TB[7], c8="#")), 8, 19,
        "A2 cannot reach the red button (6, 9) from the green button (5, 6)"),
    "W walled off": (edit(edit(edit(RV, 3, ". # . .").splitlines(), 4, "# W # .").splitlines(),
                          5, ". # . ."), 4, 3,
                     "agent 1 cannot reach the rendezvous cell W (2, 1) from its start (0, 0)"),
    "a goal walled off": (edit(edit(RV, 4, ". W . #").splitlines(), 5, ". . # ."), 6, 1,
                          "agent 1 cannot reach its goal (3, 3) from the rendezvous cell W"),
}


@pytest.mark.parametrize("case", UNREACHABLE)
def test_maps_whose_task_cannot_be_done_are_rejected_with_the_reason(case, tmp_path) -> None:
    text, line, col, problem = UNREACHABLE[case]
    path = tmp_path / "my.map"
    path.write_text(text)
    with pytest.raises(MapError) as err:
        get_map(str(path))  # train.py --task my.map: a ValueError, one clear line
    e = err.value
    assert isinstance(e, ValueError) and problem in e.problem, str(e)
    assert (e.source, e.line, e.col) == (str(path), line, col), str(e)
    assert str(e).startswith(f"{path}:{line}:{col}: not solvable: ")


def test_loading_and_checking_a_map_needs_no_torch(tmp_path) -> None:
    path = tmp_path / "my.map"
    path.write_text(UNREACHABLE["G walled in"][0])
    code = ("import sys\nfrom deeprm.envs.named import get_map\nget_map('rendezvous-10')\n"
            f"try:\n get_map({str(path)!r})\nexcept ValueError as e:\n print(e)\n"
            "print('torch' in sys.modules)")
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                          text=True, timeout=120)
    assert proc.stdout.splitlines()[-1] == "False" and "not solvable" in proc.stdout, \
        proc.stdout + proc.stderr


def test_map_files_that_are_not_utf8_name_the_file_and_line(tmp_path) -> None:
    path = tmp_path / "latin1.map"
    path.write_bytes("\n".join(TB).replace("# 3 .", "# 3 \xe9", 1).encode("latin-1"))
    with pytest.raises(MapError) as err:
        get_map(str(path))
    assert str(err.value) == f"{path}:2:19: not UTF-8 text (byte 0xe9)"


THREE_BUTTONS_DRAWN = """\
  0 1 2 3 4 5 6 7 8 9
0 1 . Y # . 2 . # 3 .
1 . . . # . . . # . .
2 . . . # y y y # e e
3 . . . # y y y # e e
4 . . . # . . . # . .
5 . . . # . . E . . .
6 . . . # . . . . . R
7 . . . # # # # # # #
8 . . . . . r r r r G
9 . . . . . r r r r .
"""


def test_draw_three_buttons() -> None:
    m = get_map("three-buttons")
    assert draw_map(m) == THREE_BUTTONS_DRAWN
    drawn = draw_map(m, positions=[(8, 9), (6, 9), (6, 9)], open_doors={"yellow", "red"})
    rows = drawn.splitlines()
    assert rows[3] == "2 . . . # _ _ _ # e e"
    assert rows[7] == "6 . . . # . . . . . *"
    assert rows[9] == "8 . . . . . _ _ _ _ 1"
    assert rows[1] == "0 . . Y # . . . # . ."
    assert rows[-1] == "at:  A1 (8,9)  A2 (6,9)  A3 (6,9)"
    with pytest.raises(ValueError, match="2 positions for 3 agents"):
        draw_map(m, positions=[(0, 0), (0, 1)])
    with pytest.raises(ValueError, match="unknown door colours"):
        draw_map(m, open_doors={"blue"})


def test_draw_rendezvous_legend_and_wide_header() -> None:
    text = draw_map(get_map("rendezvous-10"))
    assert "6 . . . . . . . . . @" in text  # A10 starts on (6,9)
    assert text.splitlines()[11].startswith("W (3,4):  A1 (0,0)->(9,7)  A2 (0,3)->(7,9)")
    assert "A10 (6,9)->(8,0)" in text
    wide = parse_map("task: rendezvous\n1" + " ." * 10 + " W\n." + " ." * 11 + "\ngoal 1: 1,0\n")
    head = draw_map(wide).splitlines()
    assert head[0] == "                      1 1"
    assert head[1] == "  0 1 2 3 4 5 6 7 8 9 0 1"
