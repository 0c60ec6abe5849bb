"""The compiled closed loop of UVMSWorld is exactly the law followed by the plant's RK4 step.

``UVMSWorld.step`` runs its control periods in one compiled loop (controllers/uvms_loop_kernels.py);
these tests compose the same period by hand from the public pieces (the controller's ``__call__`` and
``rk4_step``) and require the same bits, so the loop cannot drift from the law or the plant (order of
the adaptive update, the time of each period, the current at the RK4 stages, energies).
"""

from __future__ import annotations

import numpy as np
import pytest

from shoal.controllers.uvms import UVMSSubRegionController
from shoal.envs.physics.uvms_plant import rk4_step
from shoal.envs.tasks.round_regions import Cylinder, Sphere
from shoal.envs.tasks.unions import IntersectionPotential
from shoal.envs.tasks.uvms_scenarios import make_uvms_scenario
from shoal.envs.uvms_world import UVMSWorld


def _start(world: UVMSWorld, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    x0 = world.scenario.initial_state((world.n_envs,))
    x0[:, :3] += 0.03 * rng.normal(size=(world.n_envs, 3))
    world.reset(x0)
    return x0


VARIANTS = [("uvms-sim1", {}), ("uvms-robust", {}), ("uvms-robust", {"current": "measured", "regressor": "coupled"})]


@pytest.mark.parametrize("name, options", VARIANTS)
def test_compiled_periods_equal_law_then_rk4_bit_for_bit(name, options):
    world = UVMSWorld(name, 2, controller_overrides=options or None)
    x = _start(world, 0).copy()
    ctrl = UVMSSubRegionController.from_scenario(world.scenario, **options)
    ctrl.reset((2,))
    extra = np.random.default_rng(1).normal(scale=3.0, size=(2, world.n_dof))
    steps = 7
    world.step(extra, substeps=steps)
    energy = np.zeros(2)
    current = world.scenario.current
    for k in range(steps):
        t = np.full(2, k * world.dt)
        tau = ctrl(x, world.scenario.reference(t), t) + extra
        energy += np.sum(tau[:, :6] ** 2, axis=-1) * world.dt
        cur = None if current is None else (lambda tt: current(np.asarray(tt)[:, None]))
        x = rk4_step(world.plant, x, tau, world.dt, t, cur)
    assert np.array_equal(world.state, x)
    assert np.array_equal(world.controller.phi_hat, ctrl.phi_hat)
    np.testing.assert_allclose(world.energy_vehicle, energy, rtol=1e-12)
    assert np.array_equal(world.last_tau, tau)
    assert np.array_equal(world.steps, [steps, steps])


def test_results_do_not_depend_on_the_thread_count():
    worlds = [UVMSWorld("uvms-sim1", 5, threads=th) for th in (1, 2, 3)]
    for w in worlds:
        _start(w, 2)
        w.step()
    for w in worlds[1:]:
        assert np.array_equal(w.state, worlds[0].state)
        assert np.array_equal(w.controller.phi_hat, worlds[0].controller.phi_hat)
        assert np.array_equal(w.step_start[2], worlds[0].step_start[2])


def test_the_law_rejects_regions_it_cannot_evaluate_at_construction():
    sc = make_uvms_scenario("uvms-sim1")
    pipe = IntersectionPotential(((1.0, Cylinder((0, 0, 0), (1, 0, 0), 0.2)),))
    with pytest.raises(ValueError, match=r"vehicle_region.*Cylinder"):
        UVMSSubRegionController.from_scenario(sc, vehicle_region=pipe)
    UVMSSubRegionController.from_scenario(sc, vehicle_region=IntersectionPotential(((1.0, Sphere(0.1)),)))


def test_world_rejects_foreign_controllers_and_bad_thread_counts():
    with pytest.raises(ValueError, match="controller"):
        UVMSWorld("uvms-sim1", 1, controller=lambda x, r, t: np.zeros(9))
    for bad in (0, 1.5, True):
        with pytest.raises(ValueError, match="threads"):
            UVMSWorld("uvms-sim1", 1, threads=bad)
    w = UVMSWorld("uvms-sim1", 1)
    w.reset()
    with pytest.raises(ValueError, match="substeps"):
        w.step(substeps=0)


def test_world_without_a_law_applies_only_the_extra_force():
    world = UVMSWorld("uvms-sim1", 1, controller=None)
    x = _start(world, 3).copy()
    extra = np.full((1, world.n_dof), 2.0)
    world.step(extra, substeps=3)
    for _ in range(3):
        x = rk4_step(world.plant, x, extra, world.dt)
    assert np.array_equal(world.state, x)
