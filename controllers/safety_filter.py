r"""Control-barrier-function safety filter on the force of any policy (pure numpy).

The filter takes the generalised force ``tau_nom (B, N, 6)`` that a policy demands
(analytic law, learned policy, residual sum) and returns the force closest to it, in
the thrusters' normalised metric, that keeps every vehicle-vehicle and vehicle-obstacle
barrier condition below. It is batched over all vehicles of all environments.

Barriers (relative degree two: position is the constraint, force the input)
---------------------------------------------------------------------------
Vehicle ``i`` at ``p_i`` (NED) with NED velocity ``pdot_i = R_i v_i``. Its acceleration is
affine in the force (nominal model of the vehicle, no current)::

    pddot_i = a0_i + B_i tau_i,   B_i = R_i [M^-1]_{1:3, :},
    a0_i = R_i (nudot_i(tau = 0)_{1:3} + omega_i x v_i)                            (1)

* **Pair** ``(i, j)``: ``h_ij = |p_i - p_j| - D_ij`` with ``D_ij = d_s + m + e_p(age_ij)``
  (``d_s = safety_distance``, ``m = safety_margin``, ``e_p`` below). With
  ``n = (p_i - p_j) / |p_i - p_j|``, ``w = pdot_i - pdot_j``::

      hdot  = n . w,     hddot = n . (pddot_i - pddot_j) + (|w|^2 - (n . w)^2) / |p_i - p_j|

* **Obstacle** ``k`` (:mod:`shoal.envs.tasks.obstacles`): ``h_ik = dist_ik - (d_s / 2 + m)``
  (surface distance minus hull radius and margin), ``n`` the outward surface normal, ``w =
  pdot_i - u_k`` (``u_k`` the obstacle's constant velocity), ``P`` the axes of the distance
  (all three for a sphere, north/east for a vertical cylinder), ``rho`` the distance to the
  centre or axis::

      hdot = n . w,      hddot = n . pddot_i + (|P w|^2 - (n . w)^2) / rho

Exponential CBF (higher-order CBF with linear class-K functions, Nguyen & Sreenath 2016;
Xiao & Belta 2019): with ``psi_1 = hdot + k1 h``, requiring ``psi_1dot + k2 psi_1 >= 0``::

    hddot + (k1 + k2) hdot + k1 k2 h >= 0                                           (2)

keeps ``h >= 0`` for all time when it holds from a start with ``h >= 0`` and
``psi_1 >= 0`` (the poles ``-k1``, ``-k2`` are real and negative). With (1), (2) is one linear
inequality on ``tau_i``. A pair is shared reciprocally (Wang, Ames & Egerstedt 2017): each
vehicle takes half, ``n . pddot_i >= -b / 2`` with ``b = (k1 + k2) hdot + k1 k2 h +
curvature``, so the two halves sum to (2); an obstacle is the vehicle's alone,
``n . pddot_i >= -b``.

The filter solves, per vehicle, with ``u = tau / tau_max`` (per axis)::

    min |u - u_nom|^2   s.t.  every barrier row,  and, when the scenario saturates,
                              -u_max <= A^+ tau <= u_max  (each thruster of the min-norm
                              allocation within its limit: the force is delivered exactly)

Solvers: ``"projection"`` (default) is Hildreth's dual coordinate ascent (a projection
scheme that converges to the QP's exact solution), vectorised over the vehicles whose
nominal force violates a row, or whose force as the thrusters deliver it (clipped) does when
the scenario saturates (the others pass unchanged, so the filter costs nothing where nothing
is at risk); a problem whose KKT conditions do not hold after :data:`MAX_SWEEPS` sweeps is solved
exactly by :func:`least_distance` (non-negative least squares), which also tells an infeasible QP
from a slow one. ``"qp"`` hands the same QPs to ProxQP (``proxsuite``) one by one. Both give the
same solution to the solver tolerance (tested).

Links (``age``): a neighbour known from a packet of age ``a`` is dead-reckoned,
``p_j = p_j(t - a) + pdot_j(t - a) a``. With neighbour accelerations bounded by
``abar`` (``link_accel_bound``), the estimate is off by at most ``e_p = abar a^2 / 2`` in
position and ``e_v = abar a`` in velocity, so the filter enlarges the distance to
``D_ij = d_s + m + e_p`` and uses ``hdot - e_v`` (a lower bound of the true ``hdot``):
(2) on the estimate implies (2) on the truth as far as the bound holds.

What is guaranteed and what is not
----------------------------------
Guaranteed (in continuous time, for the model (1)): if every row is feasible, the
delivered force satisfies (2) at the sampled state; with the thruster rows (saturating
scenarios) the force is delivered exactly, so saturation does not undo it. Not
guaranteed: (a) infeasibility: when the thrusters cannot deliver what the barriers
need (a vehicle already inside the margin at speed, squeezed between neighbours, or a
current stronger than the thrusters), the filter drops the thruster rows, solves the
barriers alone, lets the plant saturate, and reports ``infeasible``; (b) the
zero-order hold: (2) holds at ``t_k``, the force is held for ``dt``; the margin ``m``
absorbs the ``O(dt^2)`` drift; (c) unmodelled terms: current, model mismatch, sensor
noise and thruster faults enter (1) only through the margin; (d) the reciprocal split
assumes the neighbour runs the filter too (every vehicle of the team does).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import nnls

from shoal.envs.physics.integrator import acceleration
from shoal.envs.physics.kernel_arrays import kernel_array
from shoal.envs.physics.params import VehicleParams
from shoal.envs.physics.state import VehicleState
from shoal.envs.tasks.obstacles import ObstacleGeometry

from .safety_kernels import hildreth_batch

Array = NDArray[np.float64]

SOLVERS = ("projection", "qp")
#: Constraint slack (N-normalised units) below which a row counts as satisfied.
TOLERANCE = 1e-9
#: Largest number of Hildreth sweeps. Each problem stops as soon as its KKT conditions hold (most within a
#: few sweeps); one that does not (rows nearly opposed: a vehicle squeezed between a neighbour and an obstacle,
#: where dual coordinate ascent can need 1e5 sweeps) is solved exactly by :func:`least_distance` instead.
MAX_SWEEPS = 60
#: Iteration cap of ProxQP (``cbf_solver="qp"``): an infeasible QP ran to ProxQP's own limit, about 70 s.
PROXQP_MAX_ITER = 2000
_INACTIVE = -1e30


class NeighbourEstimate(NamedTuple):
    """What each vehicle knows of the others, ``(B, N, N, ...)`` (row ``i``: vehicle
    ``i``'s view of vehicle ``j``): position (m, NED) and NED velocity (m/s) as last
    received, their ``age`` (s) and whether anything was ever received (``known``)."""

    position: Array
    velocity: Array
    age: Array
    known: NDArray[np.bool_]

    @classmethod
    def exact(cls, state: VehicleState) -> NeighbourEstimate:
        """Perfect, instantaneous knowledge of ``state``."""
        b, n = state.batch_shape
        p = state.position
        v = np.einsum("bnij,bnj->bni", state.rotation, state.linear_velocity)
        return cls(
            np.broadcast_to(p[:, None], (b, n, n, 3)),
            np.broadcast_to(v[:, None], (b, n, n, 3)),
            np.zeros((b, n, n)),
            np.broadcast_to(~np.eye(n, dtype=bool), (b, n, n)),
        )


@dataclass(frozen=True)
class SafetyConfig:
    """Parameters of the filter (module docstring).

    Args:
        safety_distance: ``d_s``, centre-to-centre distance of two hulls (m); the hull
            radius for obstacles is ``d_s / 2``.
        margin: ``m`` (m), added to both.
        k1, k2: class-K gains of (2) (1/s).
        accel_bound: ``abar`` (m/s^2), bound on a neighbour's acceleration for stale links.
        solver: ``"projection"`` or ``"qp"``.
    """

    safety_distance: float
    margin: float = 0.1
    k1: float = 1.0
    k2: float = 1.0
    accel_bound: float = 1.0
    solver: str = "projection"

    def __post_init__(self) -> None:
        for name in ("safety_distance", "k1", "k2", "accel_bound"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"SafetyConfig.{name}: must be positive and finite, got {v}")
        if not (math.isfinite(self.margin) and self.margin >= 0):
            raise ValueError(f"SafetyConfig.margin: must be finite and >= 0, got {self.margin}")
        if self.solver not in SOLVERS:
            raise ValueError(f"SafetyConfig.solver: expected one of {SOLVERS}, got {self.solver!r}")


class FilterResult(NamedTuple):
    """The filtered force ``tau (B, N, 6)``, whether it differs from the nominal one
    (``active (B, N)``), by how much (``change (B, N)``: ``|tau - tau_nom|``, N and N m)
    and where the barrier QP was infeasible with the thruster limits (``infeasible``)."""

    tau: Array
    active: NDArray[np.bool_]
    change: Array
    infeasible: NDArray[np.bool_]


class Constraints(NamedTuple):
    """Barrier rows ``g . tau >= c``: ``g (B, N, m, 6)``, ``c (B, N, m)`` (inactive rows
    have ``g = 0``, ``c = -1e30``)."""

    g: Array
    c: Array


class CBFSafetyFilter:
    """The exponential-CBF filter of the module docstring.

    Args:
        plant: the vehicle model of (1) (its mass matrix, damping, restoring terms).
        config: :class:`SafetyConfig`.
        thruster_limits: add the thruster rows (scenarios whose plant saturates).
    """

    def __init__(self, plant: VehicleParams, config: SafetyConfig, thruster_limits: bool) -> None:
        if plant.thrusters is None:
            raise ValueError("CBFSafetyFilter: the vehicle has no thrusters (tau_max unknown)")
        self.plant = plant
        self.config = config
        self.tau_max = np.asarray(plant.thrusters.tau_max, dtype=float)
        self.m_inv_lin = np.asarray(plant.mass_matrix_inverse, dtype=float)[:3, :]  # (3, 6)
        self.thruster_limits = bool(thruster_limits)
        if self.thruster_limits:
            pinv = np.linalg.pinv(np.asarray(plant.thrusters.allocation, dtype=float))  # (n_thr, 6)
            limit = np.asarray(plant.thrusters.max_thrust, dtype=float)
            rows = pinv * self.tau_max  # in normalised u
            self._thr_g = np.concatenate([rows, -rows])  # (2 n_thr, 6): g . u >= c
            self._thr_c = np.concatenate([-limit, -limit])
        else:
            self._thr_g = np.zeros((0, 6))
            self._thr_c = np.zeros(0)

    # ------------------------------------------------------------------ model (1)
    def drift_and_input(self, state: VehicleState) -> tuple[Array, Array]:
        """``a0 (B, N, 3)`` and ``B (B, N, 3, 6)`` of (1) (NED, m/s^2 and m/s^2 per N)."""
        nudot0 = acceleration(self.plant, state.data, np.zeros(6))
        rot = state.rotation
        body = nudot0[..., :3] + np.cross(state.angular_velocity, state.linear_velocity)
        a0 = np.einsum("...ij,...j->...i", rot, body)
        return a0, rot @ self.m_inv_lin

    # ------------------------------------------------------------------ rows
    def constraints(
        self, state: VehicleState, neighbours: NeighbourEstimate | None, obstacles: ObstacleGeometry | None
    ) -> Constraints:
        """The barrier rows of every vehicle (pairs first, then obstacles)."""
        cfg = self.config
        k1, k2 = cfg.k1, cfg.k2
        a0, b_in = self.drift_and_input(state)
        p = state.position
        v = np.einsum("bnij,bnj->bni", state.rotation, state.linear_velocity)
        normals, bounds, shares = [], [], []
        if neighbours is not None and state.batch_shape[1] > 1:
            age = neighbours.age
            pj = neighbours.position + neighbours.velocity * age[..., None]
            r = p[:, :, None, :] - pj
            dist = np.sqrt(np.einsum("...i,...i->...", r, r))
            safe = np.maximum(dist, 1e-9)
            n = r / safe[..., None]
            w = v[:, :, None, :] - neighbours.velocity
            nw = np.einsum("...i,...i->...", n, w)
            curv = np.maximum(np.einsum("...i,...i->...", w, w) - nw * nw, 0.0) / safe
            e_p = 0.5 * cfg.accel_bound * age * age
            h = dist - (cfg.safety_distance + cfg.margin + e_p)
            hdot = nw - cfg.accel_bound * age
            b = (k1 + k2) * hdot + k1 * k2 * h + curv
            b = np.where(neighbours.known, b, np.inf)
            normals.append(n)
            bounds.append(b)
            shares.append(np.full(b.shape[-1], 0.5))
        if obstacles is not None and obstacles.distance.shape[-1] > 0:
            n = obstacles.normal
            w = v[:, :, None, :] - obstacles.velocity
            nw = np.einsum("...i,...i->...", n, w)
            pw = w * obstacles.axes
            curv = np.maximum(np.einsum("...i,...i->...", pw, pw) - nw * nw, 0.0) / obstacles.radius_of_curvature
            h = obstacles.distance - (cfg.safety_distance / 2 + cfg.margin)
            b = (k1 + k2) * nw + k1 * k2 * h + curv
            normals.append(n)
            bounds.append(b)
            shares.append(np.ones(b.shape[-1]))
        if not normals:
            shape = state.batch_shape
            return Constraints(np.zeros((*shape, 0, 6)), np.zeros((*shape, 0)))
        n = np.concatenate(normals, axis=2)  # (B, N, m, 3)
        b = np.concatenate(bounds, axis=2)
        share = np.concatenate(shares)
        g = np.einsum("bnmi,bnij->bnmj", n, b_in)  # n^T B_i
        c = -share * b - np.einsum("bnmi,bni->bnm", n, a0)
        inactive = ~np.isfinite(b)
        c = np.where(inactive, _INACTIVE, c)
        g = np.where(inactive[..., None], 0.0, g)
        return Constraints(g, c)

    # ------------------------------------------------------------------ filter
    def filter(
        self,
        tau: Array,
        state: VehicleState,
        neighbours: NeighbourEstimate | None,
        obstacles: ObstacleGeometry | None,
    ) -> FilterResult:
        """The filtered force for the nominal ``tau (B, N, 6)`` at the (measured) ``state``."""
        tau = np.asarray(tau, dtype=float)
        rows = self.constraints(state, neighbours, obstacles)
        violated = (np.einsum("bnmj,bnj->bnm", rows.g, tau) < rows.c - TOLERANCE).any(axis=-1)
        if self.thruster_limits:  # the plant delivers the clipped force: a row it breaks is at risk too
            delivered, _ = self.plant.thrusters.realise(tau, "clip")
            violated |= (np.einsum("bnmj,bnj->bnm", rows.g, delivered) < rows.c - TOLERANCE).any(axis=-1)
        out = tau.copy()
        infeasible = np.zeros(violated.shape, dtype=bool)
        if violated.any():
            idx = np.nonzero(violated)
            u_nom = tau[idx] / self.tau_max
            g_b = rows.g[idx] * self.tau_max  # rows in u
            c_b = rows.c[idx]
            u, bad = self.solve(u_nom, g_b, c_b)
            out[idx] = u * self.tau_max
            infeasible[idx] = bad
        delta = out - tau
        change = np.sqrt(np.einsum("...i,...i->...", delta, delta))
        return FilterResult(out, violated, change, infeasible)

    def solve(self, u_nom: Array, g_b: Array, c_b: Array) -> tuple[Array, NDArray[np.bool_]]:
        """Solve the QPs of ``K`` vehicles in normalised force ``u``: ``u_nom (K, 6)``,
        barrier rows ``g_b (K, m, 6)``, ``c_b (K, m)`` plus the thruster rows. Returns
        ``u (K, 6)`` and which were infeasible with the thruster rows (those are solved
        on the barrier rows alone)."""
        k = u_nom.shape[0]
        n_thr = self._thr_g.shape[0]
        g = np.concatenate([g_b, np.broadcast_to(self._thr_g, (k, n_thr, 6))], axis=1)
        c = np.concatenate([c_b, np.broadcast_to(self._thr_c, (k, n_thr))], axis=1)
        solver = hildreth if self.config.solver == "projection" else proxqp_solve
        u, ok = solver(u_nom, g, c)
        bad = ~ok
        if bad.any() and n_thr:
            u[bad], _ = solver(u_nom[bad], g_b[bad], c_b[bad])
        return u, bad


def hildreth(u_nom: Array, g: Array, c: Array, max_sweeps: int = MAX_SWEEPS) -> tuple[Array, NDArray[np.bool_]]:
    """``argmin |u - u_nom|^2 s.t. g u >= c`` for ``K`` problems at once by Hildreth's
    dual coordinate ascent (exact at convergence): ``u_nom (K, d)``, ``g (K, m, d)``,
    ``c (K, m)``. A problem stops when the KKT conditions hold within :data:`TOLERANCE`
    (every row satisfied, complementary slackness), or after ``max_sweeps``; a problem that
    has not converged by then is solved exactly by :func:`least_distance`. Returns ``u``
    and whether it satisfies every row (``False``: the rows are infeasible).
    Each problem stops on its own, so its result does not depend on the other problems
    of the batch (an environment of a batch equals a single one). Compiled
    (:func:`.safety_kernels.hildreth_batch`): the sweeps of a vehicle whose barrier is active ran
    as numpy calls on the batch before, row by row, and cost most of a VecEnv step in the transit."""
    u_nom, g, c = kernel_array(u_nom), kernel_array(g), kernel_array(c)
    u = np.empty_like(u_nom)
    ok = np.empty(u_nom.shape[0], dtype=bool)
    converged = np.empty(u_nom.shape[0], dtype=bool)
    hildreth_batch(u_nom, g, c, int(max_sweeps), TOLERANCE, u, ok, converged)
    for k in np.flatnonzero(~converged):  # rare: solved exactly (a feasible QP reported infeasible before)
        u[k], ok[k] = least_distance(u_nom[k], g[k], c[k])
    return u, ok


def least_distance(u_nom: Array, g: Array, c: Array) -> tuple[Array, bool]:
    """``argmin |u - u_nom|^2 s.t. g u >= c`` (``g (m, d)``) exactly, as a least-distance programme solved by
    non-negative least squares (Lawson & Hanson 1974, ch. 23; ``scipy.optimize.nnls``): with ``x = u - u_nom``,
    ``h = c - g u_nom``, ``E = [g^T; h^T]`` and ``z = argmin_{z >= 0} |E z - e_{d+1}|``, the residual ``r`` is
    zero exactly when the rows are infeasible, and otherwise ``x = -r_{1:d} / r_{d+1}``. Returns ``u`` and whether
    it satisfies every row within :data:`TOLERANCE` (infeasible: ``u_nom`` and ``False``)."""
    rows = c > _INACTIVE / 10  # the padding rows of unknown neighbours, 0 >= -1e30
    gg, h = g[rows], c[rows] - g[rows] @ u_nom
    if not rows.any():
        return u_nom.copy(), True
    e = np.vstack([gg.T, h[None]])
    target = np.zeros(e.shape[0])
    target[-1] = 1.0
    z, _ = nnls(e, target, maxiter=50 * e.shape[1])
    r = e @ z - target
    if not abs(r[-1]) > 1e-12:
        return u_nom.copy(), False
    u = u_nom - r[:-1] / r[-1]
    return u, bool(np.all(g @ u - c >= -TOLERANCE))


def proxqp_solve(u_nom: Array, g: Array, c: Array) -> tuple[Array, NDArray[np.bool_]]:
    """The same problems as :func:`hildreth`, each solved by ProxQP (``proxsuite``, an
    optional dependency of the ``dev`` extra)."""
    try:
        from proxsuite import proxqp
    except ImportError:
        raise ImportError(
            "cbf_solver='qp' needs proxsuite (pip install 'proxsuite>=0.8', in the dev extra); "
            "cbf_solver='projection' needs nothing"
        ) from None

    k, m, d = g.shape
    u = u_nom.copy()
    ok = np.zeros(k, dtype=bool)
    h = np.eye(d)
    upper = np.full(m, 1e20)
    for i in range(k):
        res = proxqp.dense.solve(h, -u_nom[i], None, None, g[i], c[i], upper, eps_abs=1e-12, eps_rel=0.0,
                                 max_iter=PROXQP_MAX_ITER)  # fmt: skip
        u[i] = res.x
        ok[i] = bool((g[i] @ res.x - c[i] >= -1e-6).all()) and np.isfinite(res.x).all()
    return u, ok
