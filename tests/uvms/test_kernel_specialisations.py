"""Each compiled UVMS kernel is compiled once, whatever form the data come in.

numba compiles one specialisation per combination of argument types, and a read-only array (a
broadcast scalar, a row already of the right shape passed through ``np.ascontiguousarray``) is a type
of its own. Before :func:`shoal.envs.physics.kernel_arrays.kernel_array` a scenario that gave the
joint-limit weights as a vector, or a law told the current, compiled the closed loop a second time
(about a minute each on a fresh install). This test drives the public entry points with scalars,
vectors, read-only and float32 inputs in a fresh interpreter and counts the specialisations.

Literal flags are not counted: a flag that compiled code passes as a constant (the plant's forward
dynamics calls ``env_lhs`` with ``has_a=False``) is typed ``Literal[bool]`` and one passed from Python
(the numpy model API's inverse dynamics) ``bool``, so ``env_lhs`` and ``env_setup`` compile twice in a
process that uses both; that costs seconds and is the intended constant folding of the plant's path.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from shoal.envs.physics.kernel_arrays import kernel_array

_DRIVER = r"""
import json
import numpy as np
import gymnasium as gym
from numba.core import types
import shoal.envs
from shoal.baselines import uvms_rollout as UR
from shoal.controllers import uvms_error_kernels, uvms_kernels, uvms_loop_kernels
from shoal.controllers.uvms import UVMSSubRegionController
from shoal.envs.physics import arm, arm_kernels, uvms_batch_kernels, uvms_dynamics, uvms_jacobians
from shoal.envs.physics import uvms_kernels as plant_kernels, uvms_link_kernels
from shoal.envs.tasks.scenarios import uvms_scenario
from shoal.envs.uvms_sim import simulate_uvms

for name in ("uvms-sim1", "uvms-robust"):  # joint-limit weights a scalar, then a vector
    simulate_uvms(name, duration=0.01)
sc = uvms_scenario("uvms-robust-disturbed", duration=0.1)
for policy in ("uvms-robust", "uvms-robust-current-ff"):  # the second is told the current
    UR.evaluate_episodes(sc, policy, [0, 1], [5, 6])
env = gym.make("shoal/UVMSSubRegion-v0")
env.reset(seed=0)
env.step(env.action_space.sample())
sc1 = uvms_scenario("uvms-sim1")
ctrl = UVMSSubRegionController.from_scenario(sc1)
x = sc1.initial_state()
ref = sc1.reference(0.0)
ctrl.reset((2,))
ctrl(np.broadcast_to(x, (2, x.size)), sc1.reference(np.zeros(2)), np.zeros(2))  # read-only state
ctrl.reset(())
ctrl(x.astype(np.float32), ref, 0.0)
ctrl.reference_velocity(np.broadcast_to(x, x.shape), ref)
prm = sc1.params
q = np.broadcast_to(np.array([0.1, 0.2, 0.3]), (2, 3))  # read-only
for qq in (q, q.astype(np.float32), np.ascontiguousarray(q)):
    arm.subtask_terms(prm, qq, qq, 1.0, 1.0, q_min=-2.0, q_max=np.full(3, 2.0), c=np.ones(3))
    arm.joint_limit_gradient(qq, np.full(3, -2.0), 2.0)
    arm.arm_jacobian_dot(prm, qq, qq)
    arm.end_effector_position(prm, qq)
    uvms_jacobians.body_jacobians(prm, qq, np.broadcast_to(0.1, qq.shape))
    uvms_dynamics.mass_matrix(prm, qq)
xs = np.broadcast_to(x, (2, x.size))
uvms_dynamics.lhs(prm, xs, a=np.broadcast_to(np.ones(prm.n_dof), (2, prm.n_dof)))
nd = prm.n_dof
uvms_dynamics.regressor(prm, xs, np.broadcast_to(0.1, (2, nd)), np.zeros((2, nd)), current=(np.ones(3), np.zeros(3)))

def array_types(sig):  # a flag passed as a constant in compiled code is Literal[bool]; one from Python is bool
    return str(tuple(types.unliteral(t) for t in sig))

counts = {}
for mod in (uvms_error_kernels, uvms_kernels, uvms_loop_kernels, arm_kernels, uvms_batch_kernels, plant_kernels,
            uvms_link_kernels):
    for attr, obj in vars(mod).items():
        if hasattr(obj, "signatures") and hasattr(obj, "py_func") and obj.py_func.__module__ == mod.__name__:
            counts[f"{mod.__name__}.{attr}"] = sorted({array_types(s) for s in obj.signatures})
print(json.dumps(counts))
"""


def test_kernel_array_is_writable_contiguous_float64_and_copies_only_when_needed():
    own = np.zeros((2, 3))
    assert kernel_array(own) is own
    for value in (np.broadcast_to(1.0, (2, 3)), own.astype(np.float32), own.T, np.zeros((3, 4))[:, ::2]):
        out = kernel_array(value)
        assert out.dtype == np.float64 and out.flags.c_contiguous and out.flags.writeable
        np.testing.assert_array_equal(out, value)
    ro = np.ones(3)
    ro.flags.writeable = False
    assert kernel_array(ro).flags.writeable and kernel_array(ro) is not ro
    out = kernel_array(2.0, (4,))
    assert out.shape == (4,) and out.flags.writeable
    row = np.ones(4)
    assert kernel_array(row, (4,)) is row  # already that shape: no broadcast view, no copy
    with pytest.raises(ValueError):
        kernel_array(np.ones(3), (4,))


def test_every_kernel_is_compiled_once_for_scalars_vectors_read_only_and_float32_inputs():
    run = subprocess.run([sys.executable, "-c", _DRIVER], capture_output=True, text=True, timeout=1500)
    assert run.returncode == 0, run.stderr[-4000:]
    counts = json.loads(run.stdout.strip().splitlines()[-1])
    assert "shoal.controllers.uvms_loop_kernels.closed_loop" in counts  # the driver did reach the loop
    assert counts["shoal.controllers.uvms_loop_kernels.closed_loop"]
    twice = {name: sigs for name, sigs in counts.items() if len(sigs) > 1}
    assert not twice, "compiled more than once: " + "; ".join(
        f"{name}: {len(s)} ({' | '.join(s)})"[:600] for name, s in twice.items()
    )
