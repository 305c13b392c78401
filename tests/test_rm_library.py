"""Ground-truth RMs, and the shipped data files that must not drift from them."""

from __future__ import annotations

from pathlib import Path

import pytest

from deeprm import tasks
from deeprm.rm import equivalent, load
from deeprm.rm.library import (
    DATA_DIR,
    ORIGINAL_FILES,
    data_files,
    main,
    rendezvous_global,
    rendezvous_local,
    stale_data,
    task_rms,
    three_buttons_global,
    three_buttons_local,
    write_data,
)


def test_three_buttons() -> None:
    rm = three_buttons_global()
    assert rm.propositions == tasks.THREE_BUTTONS_PROPS
    assert rm.states == ("u0", "u1", "u2", "u3", "u4", "u5", "u6", "uA")
    assert len(rm.edges) == 12
    assert [str(e) for e in rm.outgoing("u2")] == [
        "u2 -> u3 : a2br & !a3br",
        "u2 -> u4 : a3br & !a2br",
    ]
    goal = [set(), {"by"}, {"bg"}, {"a2br"}, {"a3br"}, {"br"}, {"g"}]  # paper Example 1
    assert rm.accepts(goal) and not rm.accepts(goal[:-1])
    assert not rm.accepts([{"by"}, {"bg"}, {"a2br"}, {"a2lr"}, {"a3br"}, {"br"}, {"g"}])
    for i, n_states in enumerate((4, 5, 4)):
        local = three_buttons_local(i)
        assert local.propositions == tasks.THREE_BUTTONS_LOCAL[i]
        assert local.n_states == n_states


def test_rendezvous_global_states_and_edges() -> None:
    two = rendezvous_global(2)
    assert two.propositions == tasks.team_propositions("rendezvous", 2)
    assert two.n_states == 8 and len(two.edges) == 13
    # the original numbering: agent 1 on W is state 2, agent 2 on W is state 1
    assert two.delta_u("u0", {"r1"}) == "u2" and two.delta_u("u0", {"r2"}) == "u1"
    assert two.accepts([{"r1"}, {"r2"}, {"r"}, {"g2"}, {"g1"}])
    assert not two.accepts([{"r1"}, {"l1"}, {"r2"}, {"r"}, {"g2"}, {"g1"}])
    ten = rendezvous_global.__wrapped__(10)  # built afresh, bypassing the cache
    assert ten.n_states == 2**11 and len(ten.edges) == 15361
    assert ten == rendezvous_global(10)


def test_rendezvous_local() -> None:
    rm = rendezvous_local(3, 1)
    assert rm.propositions == ("r2", "l2", "r", "g2")
    assert [str(e) for e in rm.edges] == [
        "u0 -> u1 : r2",
        "u1 -> u0 : l2 & !r",
        "u1 -> u2 : r & !l2",
        "u2 -> uA : g2",
    ]


def test_task_rms() -> None:
    global_rm, local_rms = task_rms("rendezvous", 4)
    assert global_rm == rendezvous_global(4) and local_rms[3] == rendezvous_local(4, 3)
    assert len(task_rms("three-buttons", 3)[1]) == 3
    with pytest.raises(ValueError, match="unknown task"):
        task_rms("four-buttons", 3)


def test_shipped_json_files_equal_the_library() -> None:
    assert stale_data() == []
    files = data_files()
    assert len(files) == 4 + sum(1 + n for n in range(2, 11))
    for rel in ("three-buttons/agent2.json", "rendezvous-10/global.json"):
        assert load(DATA_DIR / rel) == files[rel]


@pytest.mark.parametrize("name", sorted(ORIGINAL_FILES))
def test_original_files_import_as_the_library_rms(name: str) -> None:
    task, n, agent = ORIGINAL_FILES[name]
    global_rm, local_rms = task_rms(task, n)
    expected = global_rm if agent is None else local_rms[agent]
    imported = load(DATA_DIR / "original-format" / name)
    assert equivalent(imported, expected) == (True, None)
    assert load(DATA_DIR / "original-format" / name, propositions=expected.propositions) == expected


def test_write_and_check_data(tmp_path: Path) -> None:
    written = write_data(tmp_path)
    assert len(written) == len(data_files())
    assert stale_data(tmp_path) == []
    (tmp_path / "three-buttons" / "agent1.json").write_text("{}", encoding="utf-8")
    (tmp_path / "rendezvous-2" / "agent2.json").unlink()
    assert stale_data(tmp_path) == ["three-buttons/agent1.json", "rendezvous-2/agent2.json"]
    assert main(["--check"]) == 0
