"""Validated vehicle parameters, thrusters and currents."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from shoal.envs.physics import (
    ConstantCurrent,
    GaussMarkovCurrent,
    SinusoidalCurrent,
    ThrusterFault,
    ThrusterLayout,
    VehicleState,
    get_vehicle,
    odin,
    step,
)


@pytest.mark.parametrize(
    ("field", "value", "match"),
    [
        ("mass", -1.0, "mass"),
        ("mass", float("nan"), "mass"),
        ("inertia", -np.eye(3), "inertia"),
        ("inertia", np.eye(2), "inertia"),
        ("damping_linear", -np.ones(6), "damping_linear"),
        ("damping_quadratic", np.full(6, np.nan), "damping_quadratic"),
        ("added_mass", -np.eye(6) * 1e3, "added_mass"),
        ("added_mass", np.triu(np.ones((6, 6))), "added_mass"),
        ("r_g", np.zeros(4), "r_g"),
        ("volume", 0.0, "volume"),
    ],
)
def test_invalid_parameters_name_the_field(field, value, match):
    with pytest.raises(ValueError, match=match):
        dataclasses.replace(odin(), **{field: value})


def test_models_and_unknown_name():
    p = odin()
    assert abs(p.mass - 115.9) < 0.5  # 0.6 m sphere, neutral in sea water
    assert p.is_paper_structure
    assert get_vehicle("bluerov2_heavy").mass == 13.5
    remus = get_vehicle("remus100")
    assert not remus.is_paper_structure and abs(remus.weight - remus.buoyancy) < 1e-9
    with pytest.raises(ValueError, match="known vehicles"):
        get_vehicle("nautilus")


def test_thruster_allocation_saturation_and_faults():
    layout = odin().thrusters
    assert layout.n_thrusters == 8
    tau = np.array([50.0, -20.0, 30.0, 5.0, -4.0, 3.0])
    delivered, u = layout.realise(tau)
    np.testing.assert_allclose(delivered, tau, atol=1e-9)  # within limits: exact
    big = np.array([5000.0, 0, 0, 0, 0, 0])
    delivered, u = layout.realise(big)
    assert np.all(np.abs(u) <= layout.max_thrust + 1e-12)
    assert delivered[0] < 5000.0
    scaled, _ = layout.realise(big, mode="scale")
    np.testing.assert_allclose(scaled[0], layout.tau_max[0], rtol=1e-9)
    weak = ThrusterFault.weakened(8, 0, 0.5)
    d_weak, _ = layout.realise(tau, fault=weak)
    assert not np.allclose(d_weak, tau)
    stuck = ThrusterFault.stuck_at(8, 4, 10.0)
    assert stuck.apply(np.zeros(8))[4] == 10.0
    with pytest.raises(ValueError, match="rank"):
        ThrusterLayout(np.eye(6)[:, :5], np.ones(5))
    with pytest.raises(ValueError, match="efficiency"):
        ThrusterFault(np.full(8, 2.0), np.full(8, np.nan))


def test_constant_current_drags_vehicle_to_water_speed():
    p = odin()
    s = VehicleState.from_fields(np.zeros((1, 3)))
    cur = ConstantCurrent(np.array([0.3, 0.0, 0.0]))
    for _ in range(400):
        s = step(p, s, np.zeros((1, 6)), 0.1, current=cur)
    assert abs(s.linear_velocity[0, 0] - 0.3) < 5e-3  # drifts with the water


def test_sinusoidal_current_is_paper_scenario():
    v, vd = SinusoidalCurrent()(np.pi)
    np.testing.assert_allclose(v, [0.3 + 0.03 * np.sin(0.5 * np.pi), 0, 0])
    np.testing.assert_allclose(vd, [0.015 * np.cos(0.5 * np.pi), 0, 0], atol=1e-15)


def test_gauss_markov_is_seeded_and_stationary():
    def run(seed):
        gm = GaussMarkovCurrent(sigma=np.array([0.1, 0.1, 0.1]), time_constant=5.0)
        gm.reset([np.random.default_rng(seed)], (1, 4))
        out = []
        for _ in range(4000):
            gm.advance(0.5)
            out.append(gm(0.0)[0][0, 0].copy())
        return np.array(out)

    a, b = run(3), run(3)
    np.testing.assert_array_equal(a, b)
    assert 0.07 < a.std() < 0.13
    with pytest.raises(ValueError, match="time_constant"):
        GaussMarkovCurrent(time_constant=0.0)


def test_remus100_added_mass_uses_exact_lamb_k_factors():
    """Lamb's k-factors from the ellipsoid integrals (quadrature, independent of the closed
    form): REMUS 100's added mass is exact, not the five digits of VEHICLES.md."""
    from scipy.integrate import quad

    from shoal.envs.physics.vehicle_models import lamb_k_factors

    a, b = 0.8, 0.095  # L = 1.6 m, D = 0.19 m

    def integral(f):
        return a * b * b * quad(f, 0, np.inf, epsabs=0, epsrel=1e-13)[0]

    alpha0 = integral(lambda u: 1.0 / ((a * a + u) ** 1.5 * (b * b + u)))
    beta0 = integral(lambda u: 1.0 / ((a * a + u) ** 0.5 * (b * b + u) ** 2))
    e2 = 1.0 - (b / a) ** 2
    k1, k2 = alpha0 / (2 - alpha0), beta0 / (2 - beta0)
    kp = e2**2 * (beta0 - alpha0) / ((2 - e2) * (2 * e2 - (2 - e2) * (beta0 - alpha0)))
    np.testing.assert_allclose(lamb_k_factors(a, b), (k1, k2, kp), rtol=1e-10)
    remus = get_vehicle("remus100")
    ix, iy = np.diag(remus.inertia)[:2]
    want = np.array([remus.mass * k1, remus.mass * k2, remus.mass * k2, 0.3 * ix, kp * iy, kp * iy])
    np.testing.assert_allclose(np.diag(remus.added_mass), want, rtol=1e-10)
    # VEHICLES.md's printed factors agree to their five digits only
    np.testing.assert_allclose((k1, k2, kp), (0.02704, 0.94870, 0.85065), rtol=2e-4)
    assert abs(k1 / 0.02704 - 1) > 1e-7
