"""``python -m shoal.baselines.bench``: its measurements return the lines the CLI prints."""

from __future__ import annotations

from shoal.baselines.bench import bench_safety_filter, main


def test_the_safety_filter_bench_returns_its_lines():
    # `--safety-only` iterates over them; the function had lost its `return` (a TypeError at the CLI)
    lines = bench_safety_filter(1, 0.01, b=2)
    assert lines and any("safety filter call" in line for line in lines)


def test_the_safety_only_cli_prints_them(capsys):
    main(["--safety-only", "--safety-rounds", "1", "--min-time", "0.01"])
    assert "safety filter call" in capsys.readouterr().out


def test_the_uvms_period_bench_returns_a_line_per_integrator_and_round():
    from shoal.baselines.bench import bench_uvms_period
    from shoal.envs.tasks.uvms_scenarios import PLANT_INTEGRATORS

    lines = bench_uvms_period(1, 0.01, b=2)
    assert len(lines) == len(PLANT_INTEGRATORS)
    for line, integrator in zip(lines, PLANT_INTEGRATORS, strict=True):
        assert f"integrator={integrator}" in line and "plant alone" in line and "the law" in line


def test_the_vector_bench_returns_a_line_per_system_and_round():
    from shoal.baselines.bench_vector import bench_gym_vector

    lines = bench_gym_vector(1, 0.01, b=2)
    assert len(lines) == 3 and all("VectorEnv" in line and "SyncVectorEnv" in line for line in lines)
