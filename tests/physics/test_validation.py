"""One set of input validators (``shoal.envs.physics.validation``), used by every layer:
the same message for the same defect, raised before any work is done."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from shoal.envs.physics import ThrusterLayout, odin
from shoal.envs.physics.validation import finite_array, non_negative_number, positive_number, real_number
from shoal.envs.tasks.regions import Box, Sphere
from shoal.envs.union_boundary_v0 import parallel_env


@pytest.mark.parametrize("bad", ["x", None, True, float("nan"), float("inf")])
def test_real_number_rejects_non_numbers(bad):
    with pytest.raises(ValueError, match=r"^Owner\.field: must be"):
        real_number("Owner", "field", bad)


def test_sign_checks_and_arrays():
    assert positive_number("O", "f", 2.5) == 2.5 and non_negative_number("O", "f", 0) == 0.0
    with pytest.raises(ValueError, match=r"O\.f: must be a real number, got '2\.5'"):  # not parsed: float("2.5")
        positive_number("O", "f", "2.5")
    with pytest.raises(ValueError, match=r"O\.f: must be finite and > 0, got 0"):
        positive_number("O", "f", 0)
    with pytest.raises(ValueError, match=r"O\.f: must be finite and >= 0, got -1"):
        non_negative_number("O", "f", -1)
    a = finite_array("O", "a", [[1, 2]], (1, None), readonly=True)
    assert a.shape == (1, 2) and not a.flags.writeable
    with pytest.raises(ValueError, match=r"O\.a: expected shape \(3\), got \(2,\)"):
        finite_array("O", "a", [1, 2], (3,))
    with pytest.raises(ValueError, match=r"O\.a: contains non-finite values"):
        finite_array("O", "a", [1, np.nan], (2,))


@pytest.mark.parametrize(
    ("build", "message"),
    [
        (lambda: dataclasses.replace(odin(), mass=-1.0), r"VehicleParams\.mass: must be finite and > 0"),
        (lambda: dataclasses.replace(odin(), r_g=(0, 0, np.nan)), r"VehicleParams\.r_g: contains non-finite"),
        (lambda: ThrusterLayout(np.full((6, 2), np.nan), (1.0, 1.0)), r"ThrusterLayout\.allocation: contains"),
        (lambda: Sphere(radius=-1.0), r"Sphere\.radius: must be finite and > 0"),
        (lambda: Box(half_widths=(1.0, 1.0)), r"Box\.half_widths: expected shape \(3\)"),
        (lambda: parallel_env(p0=-1.0), r"^p0: must be finite and > 0"),
        (lambda: parallel_env(effort_weight=float("nan")), r"^effort_weight: must be finite"),
    ],
    ids=["params-scalar", "params-array", "thrusters", "region-scalar", "region-array", "env-p0", "env-weight"],
)
def test_every_layer_uses_the_shared_messages(build, message):
    with pytest.raises(ValueError, match=message):
        build()


def _packed_state(n: int = 2) -> np.ndarray:
    x = np.zeros((n, 13))
    x[:, 3] = 1.0  # unit quaternion
    return x


@pytest.mark.parametrize(
    "x, tau, dt, message",
    [(np.full((2, 13), np.nan), np.zeros(6), 0.01, "x: contains non-finite"),
     (_packed_state(), np.array([np.nan] * 6), 0.01, "tau: contains non-finite"),
     (_packed_state(), np.ones(6) * (1 + 1j), 0.01, "tau: expected real numbers"),
     (_packed_state().tolist(), np.zeros(6), float("nan"), "dt: must be a finite number"),
     (np.zeros((2, 12)), np.zeros(6), 0.01, "x: expected packed states"),
     (_packed_state(), np.zeros(5), 0.01, "tau: expected shape"),
     (np.zeros((2, 13)), np.zeros(6), 0.01, "x: a quaternion .* of zero norm"),
     (_packed_state(), np.zeros(6), True, "dt: must be a finite number")],
)  # fmt: skip
def test_the_public_integrator_and_derivative_check_their_input(x, tau, dt, message):
    """``rk4_step`` and ``state_derivative`` (for callers with an integrator of their own) raise before any
    work, naming the argument, instead of returning NaN or dropping an imaginary part."""
    from shoal.envs.physics import rk4_step, state_derivative

    with pytest.raises(ValueError, match=message):
        rk4_step(odin(), x, tau, dt)
    if not message.startswith("dt"):
        with pytest.raises(ValueError, match=message):
            state_derivative(odin(), x, tau)
    ok = rk4_step(odin(), _packed_state().tolist(), np.zeros(6), 0.01)  # lists are arrays
    assert ok.shape == (2, 13) and np.isfinite(ok).all()


@pytest.mark.parametrize(
    "state, tau, dt, n_substeps, message",
    [(np.full(13, np.nan), np.zeros(6), 0.05, 1, "x: contains non-finite"),
     (np.zeros(13), np.zeros(6), 0.05, 1, "x: a quaternion .* of zero norm"),
     (None, np.zeros(6), "0.1", 1, "dt: must be a finite number"),
     (None, np.zeros(6), -0.1, 1, "dt: must be positive"),
     (None, np.zeros(6), 0.05, 1.5, "n_substeps: expected an integer >= 1, got 1.5"),
     (None, np.zeros(6), 0.05, 0, "n_substeps: expected an integer >= 1, got 0")],
)  # fmt: skip
def test_step_checks_its_input_as_rk4_step_does(state, tau, dt, n_substeps, message):
    from shoal.envs.physics import VehicleState, step

    x = _packed_state()[0] if state is None else state
    with pytest.raises(ValueError, match=message):
        step(odin(), VehicleState(x), tau, dt, n_substeps=n_substeps)


def test_the_public_uvms_dynamics_check_their_input():
    from shoal.envs.physics import uvms as U

    p = U.UVMSParams()
    x = U.make_state([2.2, 0.0, -1.6], [1.14, -1.8, 0.17])
    zero_q = x.copy()
    zero_q[3:7] = 0.0
    cases = [(np.full_like(x, np.nan), np.zeros(9), "state: contains non-finite"),
             (x, np.full(9, np.nan), "tau: contains non-finite"),
             (zero_q, np.zeros(9), "state: a quaternion of zero norm"),
             (x, np.ones(9) * 1j, "tau: expected real numbers")]  # fmt: skip
    for state, tau, message in cases:
        for call, extra in ((U.rk4_step, (1e-3,)), (U.state_derivative, ()), (U.forward_dynamics, ())):
            with pytest.raises(ValueError, match=message):
                call(p, state, tau, *extra)
    with pytest.raises(ValueError, match="dt: must be a real number"):
        U.rk4_step(p, x, np.zeros(9), True)
    assert np.isfinite(U.rk4_step(p, x, np.zeros(9), 1e-3)).all()


def test_a_straight_arm_is_a_clear_error_not_nan():
    """[B 12] needs the arm Jacobian of full row rank; at q = 0 (straight) it is not."""
    from shoal.controllers import UVMSSubRegionController
    from shoal.envs.physics import uvms as U
    from shoal.envs.tasks.scenarios import get_scenario

    sc = get_scenario("uvms-sim1")
    with pytest.raises(ValueError, match=r"pseudo_inverse: J J\^T is singular; \[B 12\] needs J of full row rank"):
        U.pseudo_inverse(U.arm_jacobian(sc.params, [0.0, 0.0, 0.0]))
    ctrl = UVMSSubRegionController.from_scenario(sc)
    ctrl.reset(())
    with pytest.raises(ValueError, match=r"the law is not defined at this state .* q = \[0\.0, 0\.0, 0\.0\]"):
        ctrl(U.make_state([2.2, 0.0, -1.6], [0.0, 0.0, 0.0]), sc.reference(0.0), 0.0)
    assert np.isfinite(ctrl(sc.initial_state(), sc.reference(0.0), 0.0)).all()
