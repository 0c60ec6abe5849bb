"""Throughput benchmark: ``python -m shoal.baselines.bench``.

Prints, for this machine: one RK4 step of the physics (1 x 4 vehicles, and vehicle-steps/s
at B x 4 for several B), the PettingZoo parallel env (1 env x 4 vehicles, env-steps/s and
agent-steps/s; with ``--compare-mpe N`` alternately with PettingZoo's MPE ``simple_spread``,
4 agents, when ``mpe2`` is installed) and the SB3 VecEnv at B = 1, 64 and 1024 (agent-steps/s; with
``info_level="minimal"``, the training setting, and with full per-slot info dicts), each with the
peak resident memory of the process, and the cost of the CBF safety filter at B = 64 (VecEnv step
without and with it, alternately; ``--safety-only``) and of one filter call by each solver;
then the UVMS (``--uvms``, or ``--uvms-only``): one environment step (100 control periods, law +
RK4 plant in the compiled loop) of the UVMSWorld at B = 1 and 256 (single-threaded and on every core)
and the UVMS VecEnv, as simulated seconds per wall second against the targets of issue 11 (>= 20 for
one env, >= 100 at B = 256), after the time of the first control step (loading the compiled numba
kernels, or compiling them once).
With ``--eval`` (or ``--eval-only``): evaluation episodes of ``ismail2012-disturbed`` with the
safety filter, one at a time and as batches of ``--eval-batch`` (:func:`~.rollout.rollouts`, the
path of ``shoal-eval --batch``), alternately, in seconds per episode; the policies of
``--eval-uvms-policy`` are timed the same way on ``uvms-robust-disturbed`` (e.g. ``--eval-only
--eval-policy "" --eval-uvms-policy uvms-residual-margin-ppo --eval-batch 8``).
With ``--vector-only``: the Gymnasium VectorEnvs against ``SyncVectorEnv`` of the single envs
(:mod:`.bench_vector`). Numbers only; nothing here asserts a speed.
"""

from __future__ import annotations

import argparse
import dataclasses
import resource
import time
from collections.abc import Callable

import numpy as np

from .bench_timing import timeit as _timeit
from .bench_vector import bench_gym_vector


def _peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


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


def bench_safety_filter(rounds: int, min_time: float, b: int = 64) -> list[str]:
    """Cost of ``safety_filter="cbf"``: the VecEnv step at ``B = b`` (``ismail2012-disturbed``,
    residual actions 0, i.e. the adaptive law drives and the filter acts where it must)
    without and with the filter: over the first 8 s after the reset second by second (the transit,
    where the filter acts most), then alternately ``rounds`` times; then the filter call alone, and
    one call on a batch where every vehicle violates a row, by each solver."""
    from shoal.controllers.safety_filter import CBFSafetyFilter, NeighbourEstimate, hildreth
    from shoal.envs.physics.state import VehicleState
    from shoal.envs.vec_env import UnionBoundaryVecEnv

    hildreth(np.zeros((1, 6)), np.ones((1, 1, 6)), np.zeros((1, 1)))  # the solver's machine code, before timing
    envs = {}
    for name in ("none", "cbf"):
        venv = UnionBoundaryVecEnv(n_envs=b, scenario="ismail2012-disturbed", residual=True, info_level="minimal",
                                   safety_filter=name)  # fmt: skip
        venv.seed(0)
        venv.reset()
        envs[name] = venv
    actions = np.zeros((b * 4, 6), dtype=np.float32)
    lines = []
    for w in range(8):  # the first 8 s from the reset, second by second: the filter acts most in the transit
        sec = {}
        for k, v in envs.items():
            start = time.perf_counter()
            for _ in range(20):
                v.step(actions)
            sec[k] = (time.perf_counter() - start) / 20
        none, cbf = sec["none"] * 1e3, sec["cbf"] * 1e3
        lines.append(f"safety filter t = {w}-{w + 1} s from the reset: VecEnv B={b} x 4 step {none:.2f} ms without, "
                     f"{cbf:.2f} ms with cbf: {100 * (cbf / none - 1):+.1f} %")  # fmt: skip
    for r in range(rounds):
        sec = {k: _timeit(lambda v=v: v.step(actions), min_time) for k, v in envs.items()}
        lines.append(
            f"safety filter round {r}: VecEnv B={b} x 4 step {sec['none'] * 1e3:.2f} ms without, "
            f"{sec['cbf'] * 1e3:.2f} ms with cbf: filter cost {100 * (sec['cbf'] / sec['none'] - 1):+.1f} %"
        )
    core = envs["cbf"].core
    world = core.world
    for r in range(rounds):  # the filter call alone, on the running VecEnv's own state and force
        seen = VehicleState(core.measured)
        tau_nom = core.force_for(np.zeros((b, 4, 6)))
        step = _timeit(lambda: envs["none"].step(actions), min_time)
        call = _timeit(lambda s=seen, t=tau_nom: world.safety.filter(t, s, world.neighbours(s), None), min_time)
        lines.append(f"safety filter call alone round {r}: {call * 1e3:.2f} ms = {100 * call / step:.1f} % of the "
                     f"{step * 1e3:.2f} ms VecEnv step without it")  # fmt: skip
    state = world.state
    tau = np.zeros((b, 4, 6))
    tau[:, :, 2] = np.where(np.arange(4) % 2 == 0, 1.0, -1.0) * 60.0  # everyone pushed towards a neighbour
    for solver in ("projection", "qp"):
        filt = CBFSafetyFilter(world.plant, dataclasses.replace(world.safety.config, solver=solver), True)
        sec = _timeit(lambda f=filt: f.filter(tau, state, NeighbourEstimate.exact(state), None), min_time)
        n_act = int(filt.filter(tau, state, NeighbourEstimate.exact(state), None).active.sum())
        lines.append(f"safety filter call, {n_act} of {b * 4} vehicles active, solver {solver:10s}: {sec * 1e3:.2f} ms")
    return lines


def _alone_and_batched(run: Callable[[list[int]], object], batch: int, rounds: int,
                       seed: int) -> list[tuple[float, float]]:  # fmt: skip
    """Per round, seconds per episode of ``run(seeds)`` for one seed and for ``batch`` seeds (one world),
    alternately."""
    out = []
    for _ in range(rounds):
        per = {}
        for n in (1, batch):
            start = time.perf_counter()
            run(list(range(seed, seed + n)))
            per[n] = (time.perf_counter() - start) / n
        out.append((per[1], per[batch]))
    return out


def bench_evaluation(policies: tuple[str, ...], batch: int, rounds: int, seed: int = 1000) -> list[str]:
    """Seconds per full-length episode of ``ismail2012-disturbed`` + CBF filter, one episode
    alone and ``batch`` episodes as one world, alternately for ``rounds`` rounds."""
    from .rollout import rollouts

    lines = []
    for policy in policies:
        rollouts("ismail2012-disturbed", policy, [seed], record=False, overrides={"duration": 0.1})  # imports, loading
        timings = _alone_and_batched(lambda seeds, p=policy: rollouts("ismail2012-disturbed", p, seeds, record=False,
                                     overrides={"safety_filter": "cbf"}), batch, rounds, seed)  # fmt: skip
        for r, (alone, batched) in enumerate(timings):
            lines.append(f"evaluation {policy:12s} + cbf, round {r + 1}: {alone:6.2f} s/episode alone, "
                         f"{batched:6.3f} s/episode in batches of {batch} ({alone / batched:.1f} x)")  # fmt: skip
    return lines


def bench_uvms_evaluation(policy: str, batch: int, rounds: int, seed: int = 1000,
                          duration: float | None = None) -> list[str]:  # fmt: skip
    """Seconds per episode of ``uvms-robust-disturbed`` (``duration``, default its 60 s), one episode alone and
    ``batch`` episodes as one world (:func:`~.uvms_rollout.evaluate_episodes`, the path of ``shoal-eval
    --batch``), alternately for ``rounds`` rounds."""
    from shoal.envs.tasks.scenarios import uvms_scenario

    from .uvms_rollout import evaluate_episodes

    evaluate_episodes(uvms_scenario("uvms-robust-disturbed", duration=0.1), policy, [0], [seed])  # loading
    sc = uvms_scenario("uvms-robust-disturbed", **({} if duration is None else {"duration": duration}))
    timings = _alone_and_batched(lambda seeds: evaluate_episodes(sc, policy, list(range(len(seeds))), seeds),
                                 batch, rounds, seed)  # fmt: skip
    return [f"evaluation {policy} on uvms-robust-disturbed, round {r + 1}: {alone:6.2f} s/episode alone, "
            f"{batched:6.2f} s/episode in batches of {batch} ({alone / batched:.1f} x)"
            for r, (alone, batched) in enumerate(timings)]  # fmt: skip


def bench_uvms(batch_sizes: tuple[int, ...], min_time: float) -> list[str]:
    """``UVMSWorld.step`` of one environment step (0.05 s: 100 control periods of the paper's gains at
    2 kHz, law + RK4 in the compiled loop) for ``uvms-sim1`` and ``uvms-robust`` (its current and robust
    law), single-threaded and on every core, and the UVMS VecEnv step at B = 1 and 256."""
    import os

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
    cores = os.cpu_count() or 1
    for name in ("uvms-sim1", "uvms-robust"):
        for b in batch_sizes:
            for threads in sorted({1, cores}) if b > 1 else (1,):
                world = UVMSWorld(name, b, threads=threads)
                world.reset()
                world.step()
                sec = _timeit(world.step, min_time)
                target = 20 if b == 1 else 100
                lines.append(
                    f"UVMS world  {name:11s} B={b:4d} threads={threads}: {sec * 1e3:8.2f} ms/env step  "
                    f"{b * world.scenario.env_dt / sec:7.2f} sim-s/s aggregate (target {target})  "
                    f"peak {_peak_mb():.0f} MB"
                )
    for b in (1, 256):
        venv = UVMSVecEnv(b, "uvms-sim1")
        venv.reset()
        act = np.zeros((b, venv.core.n_dof), dtype=np.float32)
        sec = _timeit(lambda venv=venv, act=act: venv.step(act), min_time)
        lines.append(f"UVMS VecEnv uvms-sim1   B={b:4d} (residual, 0.05 s steps): {b / sec:9.1f} env-steps/s  "
                     f"{b * venv.core.scenario.env_dt / sec:7.2f} sim-s/s")  # fmt: skip
    return lines


def bench_uvms_integrators(rounds: int, min_time: float, b: int = 64) -> list[str]:
    """The UVMS training VecEnv (``uvms-robust-disturbed``, residual, ``B = 64`` as in the shipped
    configs) on the RK4 plant and on the semi-implicit Euler one (``integrator``), alternated ``rounds``
    times so that the machine's drift falls on both; each line gives the ratio to the RK4 round before it."""
    from shoal.envs.tasks.uvms_scenarios import PLANT_INTEGRATORS
    from shoal.envs.uvms_vec_env import UVMSVecEnv

    lines = []
    for r in range(rounds):
        rates = {}
        for integrator in PLANT_INTEGRATORS:
            venv = UVMSVecEnv(b, "uvms-robust-disturbed", action_mode="residual",
                              scenario_options={"integrator": integrator})  # fmt: skip
            venv.reset()
            act = np.zeros((b, venv.core.n_dof), dtype=np.float32)
            venv.step(act)
            rate = rates[integrator] = b / _timeit(lambda venv=venv, act=act: venv.step(act), min_time)
            venv.close()
            lines.append(f"UVMS VecEnv uvms-robust-disturbed B={b} integrator={integrator:19s} round {r + 1}: "
                         f"{rate:7.1f} env-steps/s  x{rate / rates['rk4']:.2f} of rk4")  # fmt: skip
    return lines


def bench_uvms_period(rounds: int, min_time: float, b: int = 256) -> list[str]:
    """Where a UVMS control period goes: ``UVMSWorld`` of ``uvms-sim1`` at ``B = b`` on every core, with
    the law and with no controller (the plant alone), on the RK4 and the semi-implicit Euler plant,
    alternated ``rounds`` times; microseconds per period and environment, and the aggregate rate."""
    import os

    from shoal.envs.tasks.scenarios import uvms_scenario
    from shoal.envs.tasks.uvms_scenarios import PLANT_INTEGRATORS
    from shoal.envs.uvms_world import UVMSWorld

    cores = os.cpu_count() or 1
    lines = []
    for r in range(rounds):
        for integrator in PLANT_INTEGRATORS:
            scenario = uvms_scenario("uvms-sim1", integrator=integrator)
            per_period = {}
            for label, controller in (("law + plant", "scenario"), ("plant alone", None)):
                world = UVMSWorld(scenario, b, controller=controller, threads=cores)
                world.reset()
                world.step()
                per_period[label] = _timeit(world.step, min_time)
            law, plant = per_period["law + plant"], per_period["plant alone"]
            scale = 1e6 / (b * world.substeps)
            lines.append(
                f"UVMS period uvms-sim1 B={b} threads={cores} integrator={integrator:19s} round {r + 1}: "
                f"{law * scale:5.1f} us per period and env ({plant * scale:5.1f} plant alone, "
                f"{(law - plant) * scale:5.1f} the law)  {b * scenario.env_dt / law:6.1f} sim-s/s aggregate"
            )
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
    parser.add_argument("--safety-rounds", type=int, default=3, help="alternating rounds of the filter cost")
    parser.add_argument("--safety-only", action="store_true", help="only the safety-filter cost")
    parser.add_argument("--vector-only", action="store_true", help="only the Gymnasium VectorEnvs against "
                        "SyncVectorEnv (B = 16, 2 rounds)")  # fmt: skip
    parser.add_argument("--eval", action="store_true", help="also time evaluation episodes alone and batched")
    parser.add_argument("--eval-only", action="store_true", help="only the evaluation episodes")
    parser.add_argument("--eval-batch", type=int, default=50, help="episodes per batch for --eval (default 50)")
    parser.add_argument("--eval-rounds", type=int, default=2, help="alternating rounds for --eval (default 2)")
    parser.add_argument("--eval-policy", default="adaptive,residual-ppo", help="policies for --eval")
    parser.add_argument("--eval-uvms-policy", default="", help="UVMS policies for --eval, timed on "
                        "uvms-robust-disturbed (e.g. uvms-residual-margin-ppo,uvms-robust; default none)")  # fmt: skip
    args = parser.parse_args(argv)
    if args.eval_batch < 1 or args.eval_rounds < 1 or args.safety_rounds < 1:
        parser.error("--eval-batch, --eval-rounds and --safety-rounds: must be positive integers")
    if not 0 < args.min_time < 3600:  # also NaN
        parser.error(f"--min-time: seconds in (0, 3600), got {args.min_time}")
    only = [f"--{k.replace('_', '-')}" for k in ("physics_only", "uvms_only", "safety_only", "vector_only",
                                                 "eval_only") if getattr(args, k)]  # fmt: skip
    if len(only) > 1:
        parser.error(f"{' and '.join(only)}: choose one")

    def evaluation() -> list[str]:
        lines = bench_evaluation(tuple(p for p in args.eval_policy.split(",") if p), args.eval_batch, args.eval_rounds)
        for name in (p for p in args.eval_uvms_policy.split(",") if p):
            lines += bench_uvms_evaluation(name, args.eval_batch, args.eval_rounds)
        return lines

    def uvms() -> list[str]:
        return [*bench_uvms((1, 256), args.min_time), *bench_uvms_integrators(2, args.min_time),
                *bench_uvms_period(2, args.min_time)]  # fmt: skip

    if args.eval_only:
        for line in evaluation():
            print(line, flush=True)
        return
    if args.safety_only:
        for line in bench_safety_filter(args.safety_rounds, args.min_time):
            print(line, flush=True)
        return
    if args.vector_only:
        for line in bench_gym_vector(2, args.min_time):
            print(line, flush=True)
        return
    if args.uvms_only:
        for line in uvms():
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
    for line in bench_safety_filter(args.safety_rounds, args.min_time):
        print(line, flush=True)
    if args.uvms:
        for line in uvms():
            print(line, flush=True)
    if args.eval:
        for line in evaluation():
            print(line, flush=True)


if __name__ == "__main__":
    main()
