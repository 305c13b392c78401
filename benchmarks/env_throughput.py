"""Agent-steps per second of the envs: TorchRL wrappers vs bare dynamics vs a Python loop.

    python benchmarks/env_throughput.py [--quick] [--threads 2]

For the isolated env (ThreeButtons A2) and the team env (ThreeButtons, 3 agents), at batch
1, 64, 4096 and 16384, all in one run: the TorchRL ``EnvBase.step`` loop, the bare fast
(table-compiled) dynamics it wraps, the readable reference dynamics, and a plain Python
one-env-at-a-time loop (how the original tabular code steps). Prints a table and the
ratios the foundation issue sets goals for (wrapper <= 2x bare at 4096, >= 2e7
agent-steps/s at 4096, >= 100x the Python loop).
"""

from __future__ import annotations

import argparse
import random
import sys
import time
from collections.abc import Callable
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from python_loop import OriginalStyleThreeButtons, PythonThreeButtons  # noqa: E402

from deeprm.envs.dynamics import Dynamics, make_dynamics  # noqa: E402
from deeprm.envs.isolated_env import IsolatedGridEnv  # noqa: E402
from deeprm.envs.layout import GridMap  # noqa: E402
from deeprm.envs.named import get_map  # noqa: E402
from deeprm.envs.team_env import TeamGridEnv  # noqa: E402

BATCHES = (1, 64, 4096, 16384)


def _rates(fns: dict[str, Callable[[], None]], agent_steps_per_call: int, seconds: float,
           trials: int = 10) -> dict[str, float]:
    """Agent-steps/s of each of ``fns``: the best of ``trials`` timings of ``seconds /
    trials`` each (noise only ever slows down), the functions taking turns trial by trial,
    so that a slow stretch of a shared machine hits them alike and their ratios hold."""
    best = dict.fromkeys(fns, 0.0)
    for fn in fns.values():
        fn()  # warm-up
    for _ in range(trials):
        for name, fn in fns.items():
            n, t0 = 0, time.perf_counter()
            while (dt := time.perf_counter() - t0) < seconds / trials / len(fns):
                for _ in range(10):
                    fn()
                n += 10
            best[name] = max(best[name], n * agent_steps_per_call / dt)
    return best


def _actions(shape: tuple[int, ...], k: int = 16) -> list[torch.Tensor]:
    g = torch.Generator().manual_seed(0)
    return [torch.randint(0, 5, shape, generator=g) for _ in range(k)]


def bench_isolated(m: GridMap, b: int, seconds: float) -> dict[str, float]:
    env = IsolatedGridEnv(m, 1, b, seed=0)
    acts = _actions((b,))
    state = {"td": env.reset(), "i": 0}

    def torchrl_step():
        td = state["td"]
        td["action"] = acts[state["i"] % 16]
        state["td"] = env.step(td)["next"]
        state["i"] += 1

    comp, s = env.compiled, {"s": env.compiled.initial(b), "i": 0}

    def bare_step():
        u = torch.rand(2, b, generator=env.rng)
        s["s"], _, _ = comp.step(s["s"], acts[s["i"] % 16], u[0], u[1])
        s["i"] += 1

    ref, r = env.reference, {"c": None, "i": 0}
    r["c"], r["f"] = ref.initial(b)

    def ref_step():
        u = torch.rand(b, 2, generator=env.rng)
        out = ref.step(r["c"], r["f"], acts[r["i"] % 16][:, None], u[:, :1], u[:, 1])
        r["c"], r["f"], r["i"] = out.cells, out.flags, r["i"] + 1

    return _rates({"torchrl": torchrl_step, "bare": bare_step, "reference": ref_step}, b,
                  3 * seconds)


def bench_team(m: GridMap, b: int, seconds: float) -> dict[str, float]:
    env = TeamGridEnv(m, b, seed=0)
    acts = _actions((b, 3))
    state = {"td": env.reset(), "i": 0}

    def torchrl_step():
        td = state["td"]
        td["agents", "action"] = acts[state["i"] % 16]
        state["td"] = env.step(td)["next"]
        state["i"] += 1

    fns = {"torchrl": torchrl_step}
    for name, dyn in (("bare", env.dynamics), ("reference", make_dynamics(m))):
        st = {"i": 0}
        st["c"], st["f"] = dyn.initial(b)

        def step(dyn: Dynamics = dyn, st: dict = st) -> None:
            u = torch.rand(b, 3, generator=env.rng)
            o = dyn.step(st["c"], st["f"], acts[st["i"] % 16], u, env._no_coin)
            st["c"], st["f"], st["i"] = o.cells, o.flags, st["i"] + 1

        fns[name] = step
    return _rates(fns, 3 * b, 3 * seconds)


def self_check(m: GridMap) -> None:
    """The Python loops must produce the spec's scripted trace, like the torch dynamics."""
    from deeprm.envs.play import SCRIPTS, load_actions

    script = SCRIPTS / "three-buttons-17.actions"
    for cls in (PythonThreeButtons, OriginalStyleThreeButtons):
        env = cls(m, slip=0.0)
        trace = [env.step(row)[0] for row in load_actions(script, 3)]
        events = {t: lab for t, lab in enumerate(trace, 1) if lab}
        want = {2: ["by"], 6: ["bg"], 10: ["a2br"], 11: ["a3br"], 12: ["br"], 17: ["g"]}
        assert events == want, f"{cls.__name__} disagrees with the spec: {events}"


def bench_python_loop(cls: type[PythonThreeButtons | OriginalStyleThreeButtons], m: GridMap,
                      seconds: float) -> float:
    env, rng = cls(m, seed=0), random.Random(0)

    def step():
        _, done = env.step([rng.randrange(5) for _ in range(3)])
        if done:
            env.reset()

    return _rates({"loop": step}, 3, seconds)["loop"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="0.3 s per cell instead of 1.5 s")
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    sec = 0.3 if args.quick else 1.5
    m = get_map("three-buttons")
    self_check(m)
    loop = bench_python_loop(OriginalStyleThreeButtons, m, sec)
    lean = bench_python_loop(PythonThreeButtons, m, sec)
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads; agent-steps/s\n")
    print(f"{'env':<9} {'batch':>6} {'TorchRL':>11} {'bare fast':>11} {'reference':>11} "
          f"{'bare/TorchRL':>13} {'TorchRL/loop':>13}")
    rows = {}
    for kind, fn in (("isolated", bench_isolated), ("team", bench_team)):
        for b in BATCHES:
            r = rows[kind, b] = fn(m, b, sec)
            print(f"{kind:<9} {b:>6} {r['torchrl']:>11.3g} {r['bare']:>11.3g} "
                  f"{r['reference']:>11.3g} {r['bare'] / r['torchrl']:>12.2f}x "
                  f"{r['torchrl'] / loop:>12.0f}x", flush=True)
    print(f"{'python':<9} {1:>6} {loop:>11.3g}   (plain Python loop, stepped as the original)")
    print(f"{'python':<9} {1:>6} {lean:>11.3g}   (lean plain Python loop, no RM, no numpy)")
    print("\nGoals at batch 4096 (TorchRL wrapper): cost <= 2x bare, >= 2e7 agent-steps/s, "
          ">= 100x the Python loop")
    for kind in ("isolated", "team"):
        r = rows[kind, 4096]
        print(f"  {kind:<9} cost {r['bare'] / r['torchrl']:.2f}x bare, "
              f"{r['torchrl']:.3g} agent-steps/s, {r['torchrl'] / loop:.0f}x the original-style "
              f"loop, {r['torchrl'] / lean:.0f}x the lean loop")


if __name__ == "__main__":
    main()
