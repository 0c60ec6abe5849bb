"""Observation layout and builder of the union-boundary RL environments (pure numpy).

:class:`ObservationLayout` names the fields, their slices and their finite bounds;
:class:`ObservationBuilder` fills a batch ``(B, N, obs_dim)`` of float32 observations
from a measured state. Both are the seam that the cores of the RL front ends share: a
core decides *what* a vehicle sees (the measured state, its neighbours, the controller's
force), these classes decide *how* it is laid out and bounded.

Observation of vehicle ``i`` (float32, all vectors in the NED frame unless said
otherwise; computed from the *measured* state, i.e. with the scenario's sensor noise):

====================  ====  ==============================================================
field                 size  meaning
====================  ====  ==============================================================
``slot_offset``       3     ``eta1_i - (eta_d1 + slot_i)`` (m, NED): offset from own slot
``boundary_log1p``    L     ``log1p(P_l)`` for each boundary ``l`` (factors of ``P_T``)
``descent_dir``       3     unit vector along ``-grad P_T`` (NED); zeros where the gradient is 0
``union_log1p``       1     ``log1p(P_T)``
``body_velocity``     6     ``nu = [u v w p q r]`` (m/s, rad/s, body frame)
``euler``             3     ``[phi theta psi]`` (rad)
``target_velocity``   3     ``d eta_d1 / dt`` of the common reference (m/s, NED)
``neighbours``        6 k   per nearest neighbour (``k = 2``, nearest first): relative
                            position ``eta1_j - eta1_i`` (3) and relative NED velocity
                            ``R_j v_j - R_i v_i`` (3); zero-padded when ``N - 1 < k``
``time_fraction``     1     ``steps / horizon`` in ``[0, 1]``
``controller_force``  6     (``residual=True`` only) the analytic controller's ``tau``
                            divided by ``tau_max`` per axis
``obstacle_offset``   3     (scenarios with obstacles only) offset from the vehicle centre
                            to the nearest point of the nearest obstacle's surface (m, NED)
``neighbour_age``     k     (imperfect acoustic links only) age of what is known of each
                            neighbour shown (s); the neighbours are then the last received
                            values (:mod:`.links`), nearest by that estimate
====================  ====  ==============================================================

Every field is clipped to the finite bounds of the observation space: ``slot_offset`` to
``+-max_offset`` (beyond it the episode terminates), potentials to ``log1p(1e12)``,
velocities to ``+-20`` (relative: ``+-40``), Euler angles to ``+-pi``, relative positions
and obstacle offsets to ``+-(2 max_offset + 2 max|slot|)``, the controller force to
``+-100``. Non-finite values (a diverged environment, which terminates) are replaced by
zeros.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .physics.state import VehicleState

Array = NDArray[np.float64]

#: ``P_T`` used for a state that is not finite (or whose potential overflows).
BIG_POTENTIAL = 1e12
#: Observation bound of (relative) velocities (m/s, rad/s) and of the normalised
#: controller force; observations beyond the bounds are clipped.
VELOCITY_LIMIT = 20.0
CONTROLLER_LIMIT = 100.0
#: Observation bound of the age of neighbour information (s).
AGE_LIMIT = 1000.0


@dataclass(frozen=True)
class ObservationLayout:
    """Names, sizes, slices and bounds of the per-vehicle observation vector.

    Args:
        n_boundaries: ``L``, boundaries of the union.
        n_neighbours: ``k``, nearest neighbours shown.
        residual: include ``controller_force``.
        obstacles: include ``obstacle_offset``.
        max_offset: bound of ``slot_offset`` (m).
        max_slot: largest ``|slot|`` component (m), for the relative-position bound.
        links: include ``neighbour_age`` (imperfect links).
    """

    n_boundaries: int
    n_neighbours: int
    residual: bool
    obstacles: bool
    max_offset: float
    max_slot: float
    links: bool = False

    @property
    def fields(self) -> tuple[tuple[str, int], ...]:
        """``(name, size)`` in vector order."""
        out = [
            ("slot_offset", 3),
            ("boundary_log1p", self.n_boundaries),
            ("descent_dir", 3),
            ("union_log1p", 1),
            ("body_velocity", 6),
            ("euler", 3),
            ("target_velocity", 3),
            ("neighbours", 6 * self.n_neighbours),
            ("time_fraction", 1),
        ]
        if self.residual:
            out.append(("controller_force", 6))
        if self.obstacles:
            out.append(("obstacle_offset", 3))
        if self.links:
            out.append(("neighbour_age", self.n_neighbours))
        return tuple(out)

    @property
    def slices(self) -> dict[str, slice]:
        """Field name -> slice of the observation vector."""
        out: dict[str, slice] = {}
        start = 0
        for name, size in self.fields:
            out[name] = slice(start, start + size)
            start += size
        return out

    @property
    def dim(self) -> int:
        return sum(size for _, size in self.fields)

    @property
    def relative_position_limit(self) -> float:
        """Bound of relative positions and obstacle offsets (m)."""
        return 2.0 * self.max_offset + 2.0 * self.max_slot

    def bounds(self) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        """``(low, high)`` float32 vectors of length :attr:`dim` (module docstring)."""
        log_big = float(np.log1p(BIG_POTENTIAL))
        rel_pos = self.relative_position_limit
        limits = {
            "slot_offset": (-self.max_offset, self.max_offset),
            "boundary_log1p": (0.0, log_big),
            "descent_dir": (-1.0, 1.0),
            "union_log1p": (0.0, log_big),
            "body_velocity": (-VELOCITY_LIMIT, VELOCITY_LIMIT),
            "euler": (-math.pi, math.pi),
            "target_velocity": (-VELOCITY_LIMIT, VELOCITY_LIMIT),
            "time_fraction": (0.0, 1.0),
            "controller_force": (-CONTROLLER_LIMIT, CONTROLLER_LIMIT),
            "obstacle_offset": (-rel_pos, rel_pos),
            "neighbour_age": (0.0, AGE_LIMIT),
        }
        slices = self.slices
        low = np.zeros(self.dim, dtype=np.float32)
        high = np.zeros(self.dim, dtype=np.float32)
        for name, (lo, hi) in limits.items():
            if name in slices:
                low[slices[name]], high[slices[name]] = lo, hi
        nb = slices["neighbours"]
        for j in range(self.n_neighbours):
            base = nb.start + 6 * j
            low[base : base + 3], high[base : base + 3] = -rel_pos, rel_pos
            low[base + 3 : base + 6] = -2 * VELOCITY_LIMIT
            high[base + 3 : base + 6] = 2 * VELOCITY_LIMIT
        return low, high


def position_velocity(state: VehicleState) -> Array:
    """``[eta1, R v]`` of every vehicle ``(B, N, 6)``: position and NED linear velocity."""
    pv = np.empty((*state.batch_shape, 6))
    pv[..., :3] = state.position
    pv[..., 3:] = np.einsum("bnij,bnj->bni", state.rotation, state.linear_velocity)
    return pv


def nearest_neighbours(state: VehicleState, k: int) -> Array:
    """Relative ``[position, NED velocity]`` of the ``k`` nearest other vehicles of each
    vehicle ``(B, N, k, 6)``, nearest first (exact, instantaneous knowledge)."""
    b, n = state.batch_shape
    order = np.argsort(state.separations, axis=-1, kind="stable")[..., :k]  # (B, N, k)
    pv = position_velocity(state)
    flat = order + (np.arange(b) * n)[:, None, None]  # index into the (B * N) vehicles
    return np.take(pv.reshape(-1, 6), flat, axis=0) - pv[:, :, None, :]


def estimated_neighbours(state: VehicleState, estimate, k: int) -> tuple[Array, Array]:
    """Relative ``[position, NED velocity]`` ``(B, N, k, 6)`` of the ``k`` nearest others
    as the links report them (:class:`~shoal.controllers.safety_filter.NeighbourEstimate`:
    last received values), nearest first by that estimate, and their ages ``(B, N, k)``."""
    pv = position_velocity(state)
    rel = np.concatenate([estimate.position, estimate.velocity], axis=-1) - pv[:, :, None, :]
    dist = np.sqrt(np.einsum("...i,...i->...", rel[..., :3], rel[..., :3]))
    dist = np.where(estimate.known, dist, np.inf)
    order = np.argsort(dist, axis=-1, kind="stable")[..., :k]
    neigh = np.take_along_axis(rel, order[..., None], axis=2)
    return neigh, np.take_along_axis(np.asarray(estimate.age), order, axis=2)


def neighbour_view(state: VehicleState, estimate, k: int) -> tuple[Array | None, Array | None]:
    """``(neighbours, ages)`` shown to each vehicle: :func:`nearest_neighbours` (ages
    ``None``) with exact knowledge (``estimate is None``), :func:`estimated_neighbours`
    through the links; ``(None, None)`` for ``k = 0``."""
    if k <= 0:
        return None, None
    if estimate is None:
        return nearest_neighbours(state, k), None
    return estimated_neighbours(state, estimate, k)


def nearest_obstacle_offset(geometry) -> Array:
    """Offset ``(B, N, 3)`` (m, NED) from each vehicle to the nearest point of the nearest
    obstacle's surface (:class:`~shoal.envs.tasks.obstacles.ObstacleGeometry`)."""
    nearest = np.argmin(geometry.distance, axis=-1)[..., None, None]
    return np.take_along_axis(geometry.offset, nearest, axis=2)[:, :, 0]


@dataclass(frozen=True)
class ObservationInputs:
    """What a vehicle's observation is built from, batched ``(B, N, ...)``.

    ``state`` is the sanitised measured state and ``finite (B,)`` marks environments whose
    measured state was finite; ``union`` is ``(P_T, grad P_T, P_l)`` of that state;
    ``neighbours (B, N, k', 6)`` with ``k' <= k`` (or ``None``); ``controller_force``
    and ``obstacle_offset`` are given when the layout has those fields."""

    state: VehicleState
    finite: NDArray[np.bool_]
    slot_offset: Array
    union: tuple[Array, Array, Array]
    target_velocity: Array
    time_fraction: Array
    neighbours: Array | None = None
    neighbour_age: Array | None = None
    controller_force: Array | None = None
    obstacle_offset: Array | None = None


class ObservationBuilder:
    """Fills ``(B, N, obs_dim)`` float32 observations of a :class:`ObservationLayout`."""

    def __init__(self, layout: ObservationLayout) -> None:
        self.layout = layout
        self.slices = layout.slices
        self.dim = layout.dim
        self.low, self.high = layout.bounds()

    def build(self, x: ObservationInputs) -> NDArray[np.float32]:
        """The observations, clipped to the bounds (module docstring)."""
        with np.errstate(over="ignore"):  # a float64 beyond float32 becomes +-inf, then clipped
            return self._assemble(x)

    def _assemble(self, x: ObservationInputs) -> NDArray[np.float32]:
        st = x.state
        p_t, g, per = x.union
        # float32 from the start: each float64 value is rounded once, on assignment (values
        # beyond float32 become +-inf there and are clipped to the bounds at the end).
        out = np.zeros((*st.batch_shape, self.dim), dtype=np.float32)
        s = self.slices
        out[..., s["slot_offset"]] = x.slot_offset
        out[..., s["boundary_log1p"]] = np.log1p(np.maximum(np.minimum(per, BIG_POTENTIAL), 0.0))
        norm = np.sqrt(np.einsum("...i,...i->...", g, g))[..., None]
        # -g / |g| (0 where g = 0, on the target: 0 / tiny)
        out[..., s["descent_dir"]] = g / -np.maximum(norm, np.finfo(float).tiny)
        out[..., s["union_log1p"]] = np.log1p(np.maximum(np.minimum(p_t, BIG_POTENTIAL), 0.0))[..., None]
        out[..., s["body_velocity"]] = st.velocity
        out[..., s["euler"]] = st.euler
        out[..., s["target_velocity"]] = x.target_velocity
        if x.neighbours is not None and x.neighbours.shape[2] > 0:
            k = x.neighbours.shape[2]
            start = s["neighbours"].start
            out[..., start : start + 6 * k] = x.neighbours.reshape(*st.batch_shape, 6 * k)
        out[..., s["time_fraction"]] = x.time_fraction[:, None, None]
        if "controller_force" in s:
            out[..., s["controller_force"]] = x.controller_force
        if "obstacle_offset" in s and x.obstacle_offset is not None:
            out[..., s["obstacle_offset"]] = x.obstacle_offset
        if "neighbour_age" in s and x.neighbour_age is not None:
            k = x.neighbour_age.shape[-1]
            start = s["neighbour_age"].start
            out[..., start : start + k] = x.neighbour_age
        if not x.finite.all():
            out[~x.finite] = 0.0
        out[np.isnan(out)] = 0.0
        np.minimum(out, self.high, out=out)  # np.clip with array bounds is ~10x slower
        np.maximum(out, self.low, out=out)
        return out
