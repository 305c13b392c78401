"""``make demo``: the scripted episode reaches the goal at the optimum, and the RMs agree."""

from deeprm.demo import main


def test_demo_tour(capsys):
    main(["--steps", "50"])
    out = capsys.readouterr().out
    assert "fewest team steps without slips (oracle): 17" in out
    assert "team reward 1 at step 17; global RM in uA (final)" in out
    # step 12: red pressed; A2 and A3 finish their sub-tasks, A1 moves on to u2
    row12 = next(line for line in out.splitlines() if line.lstrip().startswith("12 "))
    assert "{br}" in row12 and row12.rstrip().endswith("u6      u2 uA uA")
