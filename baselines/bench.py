"""Throughput benchmark: ``python -m shoal.baselines.bench``.

Prints, for this machine: one RK4 step of the physics (1 x 4 vehicles, and vehicle-steps/s
at B x 4 for several B), the PettingZoo parallel env (1 env x 4 vehicles, env-steps/s and
agent-steps/s; with ``--compare-mpe N`` alternately with PettingZoo's MPE ``simple_spread``,
4 agents, when ``mpe2`` is installed) and the SB3 VecEnv at B = 1, 64 and 1024 (agent-steps/s; with
``info_level="minimal"``, the training setting, and with full per-slot info dicts), each with the
peak resident memory of the process; then the UVMS (``--uvms``, or ``--uvms-only``): one control
period of the UVMSWorld (controller + RK4 plant) at B = 1 and 256 and the UVMS VecEnv, as simulated
seconds per wall second against the targets of issue 11 (>= 20 for one env, >= 100 at B = 256), after
the time of the first control step (loading the compiled numba kernels, or compiling them once).
Numbers only; nothing here asserts a speed.
"""

from __future__ import annotations

import argparse
import resource
import time
from collections.abc import Callable

import numpy as np


def _peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _timeit(fn: Callable[[], object], min_time: float) -> float:
    """Seconds per call, repeating ``fn`` for at least ``min_time`` seconds after a warm-up
    of ``min_time / 2`` (the first second of a process runs up to 25 % slower here)."""
    start = time.perf_counter()
    while time.perf_counter() - start < 0.5 * min_time:
        fn()
    n, start = 0, time.perf_counter()
    while True:
        fn()
        n += 1
        elapsed = time.perf_counter() - start
        if elapsed >= min_time:
            return elapsed / n


def bench_physics(batch_sizes: tuple[int, ...], min_time: float) -> list[str]:
    from shoal.envs.physics import odin, rk4_step

    params = odin()
    lines = []
    for b in batch_sizes:
        x = np.zeros((b, 4, 13))
        x[..., 3] = 1.0
        x[..., 7:] = 0.1
        tau = np.ones((b, 4, 6))
        sec = _timeit(lambda x=x, tau=tau: rk4_step(params, x, tau, 0.01), min_time)
        lines.append(
            f"physics RK4   B={b:5d} x 4 vehicles: {sec * 1e6:9.1f} us/step  "
            f"{4 * b / sec:12,.0f} vehicle-steps/s  peak {_peak_mb():.0f} MB"
        )
    return lines


def bench_parallel_env(min_time: float) -> list[str]:
    from shoal.envs.union_boundary_v0 import parallel_env

    env = parallel_env()
    env.reset(seed=0)
    actions = {a: np.zeros(6, dtype=np.float32) for a in env.agents}

    def one() -> None:
        _, _, term, trunc, _ = env.step(actions)
        if any(term.values()) or any(trunc.values()):
            env.reset()

    sec = _timeit(one, min_time)
    return [
        f"parallel_env  1 env x 4 vehicles:   {1 / sec:10,.0f} env-steps/s "
        f"{4 / sec:12,.0f} agent-steps/s  peak {_peak_mb():.0f} MB"
    ]


def bench_mpe_reference(min_time: float) -> list[str]:
    """PettingZoo's MPE ``simple_spread_v3`` with 4 agents (the issue's yardstick), when the
    ``mpe2`` package is installed (``pip install mpe2``; not a dependency of shoal)."""
    try:
        from mpe2 import simple_spread_v3
    except ImportError:
        return ["MPE simple_spread (reference): mpe2 is not installed (pip install mpe2), not measured"]
    env = simple_spread_v3.parallel_env(N=4, max_cycles=25, continuous_actions=True)
    env.reset(seed=0)
    actions = {a: np.zeros(5, dtype=np.float32) for a in env.agents}

    def one() -> None:
        if not env.agents:
            env.reset()
        env.step({a: actions[a] for a in env.agents})

    sec = _timeit(one, min_time)
    return [f"MPE simple_spread_v3, 4 agents (reference): {1 / sec:10,.0f} env-steps/s"]


def bench_vec_env(batch_sizes: tuple[int, ...], min_time: float, info_level: str = "minimal") -> list[str]:
    from shoal.envs.vec_env import UnionBoundaryVecEnv

    lines = []
    for b in batch_sizes:
        venv = UnionBoundaryVecEnv(n_envs=b, info_level=info_level)
        venv.reset()
        actions = np.zeros((venv.num_envs, 6), dtype=np.float32)
        sec = _timeit(lambda venv=venv, actions=actions: venv.step(actions), min_time)
        lines.append(
            f"VecEnv({info_level:7s}) B={b:5d} x 4: {b / sec:10,.0f} env-steps/s "
            f"{venv.num_envs / sec:12,.0f} agent-steps/s  peak {_peak_mb():.0f} MB"
        )
        venv.close()
    return lines


def bench_uvms(batch_sizes: tuple[int, ...], min_time: float) -> list[str]:
    """``UVMSWorld.step`` of one control period (the paper's gains, 2 kHz) and the UVMS VecEnv step."""
    from shoal.envs.uvms_vec_env import UVMSVecEnv
    from shoal.envs.uvms_world import UVMSWorld

    lines = []
    start = time.perf_counter()
    first = UVMSWorld("uvms-sim1", 1)
    first.reset()
    first.step(substeps=1)
    lines.append(
        f"UVMS first control step (numba kernels loaded from the on-disk cache, or compiled on a fresh "
        f"install): {time.perf_counter() - start:.2f} s"
    )
    for b in batch_sizes:
        world = UVMSWorld("uvms-sim1", b)
        world.reset()
        sec = _timeit(lambda world=world: world.step(substeps=1), min_time)
        lines.append(
            f"UVMS world    B={b:5d} (uvms-sim1, control+RK4): {sec * 1e6:9.0f} us/control step  "
            f"{b * world.dt / sec:8.2f} sim-s/s aggregate (target {20 if b == 1 else 100})  peak {_peak_mb():.0f} MB"
        )
    venv = UVMSVecEnv(1, "uvms-sim1")
    venv.reset()
    act = np.zeros((1, venv.core.n_dof), dtype=np.float32)
    sec = _timeit(lambda: venv.step(act), min_time)
    lines.append(f"UVMS VecEnv   B=    1 (residual, 0.05 s steps):   {1 / sec:9.2f} env-steps/s  "
                 f"{venv.core.scenario.env_dt / sec:8.2f} sim-s/s")  # fmt: skip
    return lines


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--min-time", type=float, default=1.0, help="seconds per measurement")
    parser.add_argument("--physics-only", action="store_true")
    parser.add_argument("--uvms", action="store_true", help="also measure the UVMS (slow: ~1 min)")
    parser.add_argument("--uvms-only", action="store_true", help="measure the UVMS only")
    parser.add_argument("--compare-mpe", type=int, default=0, metavar="ROUNDS",
                        help="measure the parallel env and MPE simple_spread alternately, ROUNDS times "
                        "(needs mpe2; the machine's speed drifts, so compare within one run)")  # fmt: skip
    args = parser.parse_args(argv)
    if args.uvms_only:
        for line in bench_uvms((1, 256), args.min_time):
            print(line, flush=True)
        return
    for line in bench_physics((1, 64, 1024), args.min_time):
        print(line, flush=True)
    if args.physics_only:
        return
    for line in bench_parallel_env(args.min_time):
        print(line, flush=True)
    for _ in range(args.compare_mpe):
        for line in (*bench_mpe_reference(args.min_time), *bench_parallel_env(args.min_time)):
            print(line, flush=True)
    for level in ("minimal", "full"):
        for line in bench_vec_env((1, 64, 1024), args.min_time, level):
            print(line, flush=True)
    if args.uvms:
        for line in bench_uvms((1, 256), args.min_time):
            print(line, flush=True)


if __name__ == "__main__":
    main()
