"""The UVMS Lyapunov function [B 33]-[B 42] (UVMSSubRegionController.lyapunov) along closed-loop runs."""

from __future__ import annotations

import numpy as np
import pytest

from shoal.baselines.uvms_eval import uvms_episode_metrics
from shoal.controllers.uvms import UVMSSubRegionController
from shoal.envs.physics import uvms as U
from shoal.envs.tasks.uvms_scenarios import make_uvms_scenario
from shoal.envs.uvms_sim import simulate_uvms


def test_lyapunov_does_not_increase_in_nominal_sim1_with_the_exact_regressor():
    """Nominal plant, exact (coupled) regressor: the assumptions of [B 33]-[B 42] hold and V falls.

    (With the paper's block-diagonal regressor the arm-vehicle coupling is unmodelled and V rises
    while the restoring estimate catches the arm's weight: README "Underwater vehicle-manipulator system".)
    """
    rec = simulate_uvms("uvms-sim1", duration=0.5, controller_overrides={"regressor": "coupled"})
    v = rec["lyapunov"]
    assert v.shape == rec["t"].shape and v[0] > 0
    assert np.all(np.diff(v) <= 1e-12 * v[0])
    assert v[-1] < 0.5 * v[0]
    assert uvms_episode_metrics(rec)["lyapunov_max_increase"] <= 1e-12 * v[0]


def test_lyapunov_terms_add_up_and_use_the_plant():
    sc = make_uvms_scenario("uvms-sim1")
    ctrl = UVMSSubRegionController.from_scenario(sc)
    ctrl.reset(())
    x = U.make_state([2.3, 0.0, -1.5], [0.9, -1.5, 0.4], velocity=[0.1, 0, 0, 0, 0.05, 0], q_dot=[0.1, 0, 0])
    ref = sc.reference(1.0)
    terms = ctrl.lyapunov(sc.params, x, ref)
    assert terms["V"] == pytest.approx(sum(v for k, v in terms.items() if k != "V"), rel=1e-15)
    s = ctrl.reference_velocity(x, ref)
    m = U.mass_matrix(sc.params, U.UVMSState.of(sc.params, x).q)
    assert terms["kinetic"] == pytest.approx(0.5 * s["r"] @ m @ s["r"], rel=1e-12)
    assert terms["region"] > 0 and terms["parameters"] == 0.0  # Phi_hat(0) is the true Phi
    heavy = sc.params.with_updates(link_mass=2 * sc.params.link_mass)
    assert ctrl.lyapunov(heavy, x, ref)["parameters"] > 0
