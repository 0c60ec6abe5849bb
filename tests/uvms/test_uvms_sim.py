"""UVMS closed-loop reproduction checks ([B section 7] simulations 1 and the robust run).

The 2 s test checks the start of uvms-sim1: the vehicle sinks under the arm's unmodelled net
weight (~21 N: the block-diagonal regressor ignores the coupling) until the restoring-parameter
adaptation catches it, about 2 cm deep, inside its 5 cm sphere; the end-effector keeps its
initial 3 mm offset from the moving circle centre and the manipulability sub-task has raised
det(J J^T) by 13 %. The full 60 s runs (sub-task on and off, the robust run) take a few seconds
each with the compiled loop and are part of the default run.
"""

from __future__ import annotations

import numpy as np
import pytest

from shoal.envs.uvms_sim import simulate_uvms

FAST_DURATION = 2.0


def test_uvms_sim1_fast_reproduction():
    out = simulate_uvms("uvms-sim1", duration=FAST_DURATION)
    s = out["summary"]
    assert not s["diverged"]
    assert s["duration"] == pytest.approx(FAST_DURATION)
    assert s["max_ee_outside"] == 0.0  # end-effector never leaves its 9 cm circle
    assert s["final_ee_distance"] < 0.09
    assert s["max_vehicle_outside"] == 0.0  # vehicle never leaves its 5 cm sphere
    assert s["final_vehicle_distance"] < 0.05
    assert s["min_e0"] > 0.999 and s["final_e0"] > 0.999  # quaternion error stays near identity
    m = out["manipulability"]
    assert m[-1] > 1.1 * m[0]  # the null-space sub-task climbs det(J J^T)
    assert np.all(np.isfinite(out["tau"]))
    assert s["energy_vehicle"] > 0 and np.all(np.diff(out["energy_vehicle"]) >= 0)


def test_uvms_sim1_full_manipulability_comparison():
    on = simulate_uvms("uvms-sim1")["summary"]
    off = simulate_uvms("uvms-sim1", manipulability=False)["summary"]
    for s in (on, off):
        assert not s["diverged"]
        assert s["final_ee_outside"] == 0.0
        assert s["final_vehicle_outside"] == 0.0
        assert s["final_e0"] > 0.999
    # README table: det(J J^T) ends at 0.0823 with the sub-task, 0.0546 without (+51 %)
    assert on["final_manipulability"] >= 1.3 * off["final_manipulability"]
    assert off["final_manipulability"] == pytest.approx(off["min_manipulability"], rel=0.01)  # no climb without it


def test_simulate_uvms_outputs_and_plant_mismatch():
    from shoal.envs.physics.uvms import UVMSParams

    plant = UVMSParams().perturbed(np.random.default_rng(0), 0.2)
    out = simulate_uvms("uvms-sim2", duration=0.1, plant=plant)
    n_rec = round(0.1 / 0.05) + 1
    for key in ("t", "vehicle_distance", "vehicle_outside", "ee_distance", "ee_outside", "e0", "manipulability"):
        assert out[key].shape == (n_rec,), key
    assert out["q"].shape == (n_rec, 3) and out["tau"].shape == (n_rec, 9)
    assert out["summary"]["scenario"] == "uvms-sim2" and not out["summary"]["diverged"]
    assert plant.link_mass != UVMSParams().link_mass


def test_uvms_robust_full_run_claims():
    """[B section 7] robust simulation, 60 s, as printed: joint 2 inside its limits, the end-effector
    tracks its circles, e~0 stays near 1; the vehicle is pushed out of its sphere intersection by the
    current and, as printed, does not come back (README "Underwater vehicle-manipulator system")."""
    from shoal.baselines.uvms_eval import uvms_episode_metrics

    rec = simulate_uvms("uvms-robust")
    s = rec["summary"]
    m = uvms_episode_metrics(rec, (-2.10, 2.10))
    assert not s["diverged"]
    assert s["q2_min"] > -2.10 and s["q2_max"] < 2.10
    assert s["max_ee_outside"] == 0.0
    assert s["final_e0"] > 0.998
    assert s["max_vehicle_outside"] > 0.0  # the current pushes the vehicle out
    # README: the vehicle leaves the sphere intersection (after ~2.4 s) and does not come back
    assert m["vehicle_exits"] >= 1 and m["vehicle_reentries"] == 0
    assert s["final_vehicle_outside"] > 0.0
