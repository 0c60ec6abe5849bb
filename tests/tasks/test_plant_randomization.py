"""Domain randomisation of the true plant (``Scenario.plant_randomization``)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from shoal.envs.physics import get_vehicle
from shoal.envs.physics.integrator import advance
from shoal.envs.physics.validation import UnknownKeywordError
from shoal.envs.tasks.randomization import PlantRandomization, describe_randomization
from shoal.envs.tasks.scenarios import Scenario, get_scenario
from shoal.envs.union_boundary_v0 import parallel_env
from shoal.envs.world import MultiAUVWorld

WIDTHS = {"mass": 0.1, "added_mass": 0.2, "damping": 0.3, "buoyancy": 0.01}


def _plant_vector(p):
    return np.concatenate(([p.mass, p.volume], p.inertia.ravel(), p.added_mass.ravel(), p.damping_linear,
                           p.damping_quadratic))  # fmt: skip


def _same(p, q) -> bool:
    return bool(np.array_equal(_plant_vector(p), _plant_vector(q)))


def _world(seed, name="ismail2012-randomized", n_envs=1, **overrides):
    world = MultiAUVWorld(get_scenario(name, **overrides), n_envs)
    world.reset([seed + b for b in range(n_envs)])
    return world


def test_seeds_draw_plants_and_same_seed_same_plant():
    a, b, a_again = (_world(s).plants[0] for s in (1, 2, 1))
    assert not np.allclose(_plant_vector(a), _plant_vector(b))
    np.testing.assert_array_equal(_plant_vector(a), _plant_vector(a_again))
    one = _world(1)
    base = one.plant  # the catalogue ODIN with the scenario's 25 N thrusters
    assert not _same(one.plants[0], base) and one.plants[0].thrusters is base.thrusters
    world = _world(3)
    first = _plant_vector(world.plants[0])
    world.reset_envs([0])  # next episode, continued stream: a new plant
    assert not np.allclose(_plant_vector(world.plants[0]), first)


def test_draws_stay_within_their_bounds():
    base = get_vehicle("odin")
    rng = np.random.default_rng(0)
    spec = PlantRandomization(**WIDTHS)
    for _ in range(200):
        p = spec.sample(base, rng)
        f_mass = p.mass / base.mass
        assert 0.9 <= f_mass <= 1.1
        np.testing.assert_allclose(p.inertia, base.inertia * f_mass)
        assert 0.99 <= (p.volume / base.volume) / f_mass <= 1.01  # buoyancy on top of the mass factor
        f_added = np.diag(p.added_mass)[:3] / np.diag(base.added_mass)[:3]  # ODIN: no rotational added mass
        assert np.all((f_added >= 0.8 - 1e-12) & (f_added <= 1.2 + 1e-12))
        lin = p.damping_linear[base.damping_linear > 0] / base.damping_linear[base.damping_linear > 0]
        assert np.all((lin >= 0.7) & (lin <= 1.3))
        np.testing.assert_allclose(p.added_mass, p.added_mass.T)


def test_randomized_plant_changes_the_dynamics():
    """Same start (no jitter), same force: the trajectories differ from seed to seed."""
    ends = []
    for seed in (0, 1):
        world = _world(seed, initial_position_noise=0.0, current="none", sensor_noise=0.0)
        for _ in range(40):
            world.step(np.full((*world.batch_shape, 6), 5.0))
        ends.append(world.state.data.copy())
    assert np.abs(ends[0] - ends[1]).max() > 1e-3


def test_batched_env_equals_single_env_bit_for_bit():
    batch = _world(10, n_envs=3)
    singles = [_world(10 + b) for b in range(3)]
    tau = np.random.default_rng(0).normal(size=(3, 4, 6)) * 10
    for _ in range(20):
        batch.step(tau)
        for b, w in enumerate(singles):
            w.step(tau[b : b + 1])
    for b, w in enumerate(singles):
        np.testing.assert_array_equal(batch.state.data[b : b + 1], w.state.data)
        assert _same(batch.plants[b], w.plants[0])


def test_default_off_is_the_unrandomised_world():
    """Without the option (or with all widths zero) the world is the catalogue plant in one
    batched call, and the generator streams (jitter, nominal model, current) are untouched."""
    sc = get_scenario("ismail2012-disturbed")
    zeros = sc.with_overrides(plant_randomization={k: 0.0 for k in WIDTHS})
    worlds = [MultiAUVWorld(s, 2) for s in (sc, zeros)]
    for w in worlds:
        w.reset([4, 5])
    assert all(p is worlds[0].plant for p in worlds[0].plants)
    tau = np.full((2, 4, 6), 3.0)
    for _ in range(10):
        w = worlds[0]
        expected = advance(w.plant, w.state, w.realise(tau).tau_applied, sc.dt, w.current, w.time[:, None, None])
        for world in worlds:
            world.step(tau)
        np.testing.assert_array_equal(w.state.data, expected.data)  # one batched call, as before
    np.testing.assert_array_equal(worlds[0].state.data, worlds[1].state.data)
    # the randomised scenario draws the plant after everything else: same jitter and nominal model
    rand = MultiAUVWorld(sc.with_overrides(plant_randomization=WIDTHS), 2)
    rand.reset([4, 5])
    ref = MultiAUVWorld(sc, 2)
    ref.reset([4, 5])
    np.testing.assert_array_equal(rand.state.data, ref.state.data)
    assert all(_same(p, q) for p, q in zip(rand.nominal, ref.nominal, strict=True))
    assert not any(_same(p, q) for p, q in zip(rand.plants, ref.plants, strict=True))


def test_env_seed_draws_the_plant():
    plants = []
    for seed in (7, 7, 8):
        env = parallel_env(scenario="ismail2012-randomized")
        env.reset(seed=seed)
        plants.append(env.core.world.plants[0])
    assert _same(plants[0], plants[1]) and not _same(plants[0], plants[2])


def test_validation_serialisation_and_listing():
    sc = get_scenario("ismail2012", plant_randomization='{"mass": 0.05}')
    assert sc.plant_randomization == PlantRandomization(mass=0.05)
    assert Scenario.from_dict(json.loads(sc.to_json())) == sc
    with pytest.raises(ValueError, match=r"plant_randomization\.mass: must be in \[0, 1\)"):
        get_scenario("ismail2012", plant_randomization={"mass": 1.5})
    with pytest.raises(UnknownKeywordError, match="unexpected keyword argument 'speed'"):
        get_scenario("ismail2012", plant_randomization={"speed": 0.1})
    drawn = describe_randomization(get_scenario("ismail2012-randomized"))
    assert drawn[0].startswith("true plant: mass x U[0.9, 1.1]")
    assert describe_randomization(get_scenario("ismail2012")) == []
    assert "not the plant" in describe_randomization(get_scenario("ismail2012-mismatch"))[0]
