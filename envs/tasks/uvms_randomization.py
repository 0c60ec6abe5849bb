"""What the disturbed UVMS scenario draws per episode: current, nominal model, thruster limits, sensor noise.

:class:`UVMSDisturbance` is the ``disturbance`` field of a
:class:`~shoal.envs.tasks.uvms_scenarios.UVMSScenario` (``uvms-robust-disturbed``; ``None`` in the
printed scenarios). Every episode draws, from the environment's generator and in this order
(:meth:`UVMSDisturbance.draw`, so a seed fixes the episode whatever runs it: the Gymnasium
env, the SB3 ``VecEnv`` or ``shoal-eval``):

1. the current's mean speed ``U ~ U[current_speed]`` (m/s) and heading
   ``psi ~ U[-current_heading, +current_heading]`` (deg from north, horizontal);
2. a first-order Gauss-Markov part (stationary standard deviation ``gauss_markov_sigma``
   (m/s, NED), correlation time ``gauss_markov_time_constant``), drawn exactly at knots
   ``gauss_markov_knot_dt`` apart over the episode and interpolated linearly in between
   (from a child generator seeded by one integer of the episode's, so the episode's length
   changes neither the other draws nor the first knots);
3. the controller's nominal model ``UVMSParams.perturbed(rng, nominal_mismatch)``: the
   vehicle's mass (with its volume), inertia, added mass and damping, the links' mass and
   damping, each group scaled by ``U[1 - m, 1 + m]`` (the *plant* stays the scenario's model).
   It is the controller's ``Phi_hat(0)`` (``UVMSWorld.reset(nominal=...)``); under the printed
   robust law (``Phi_lower = 0``) only the arm's part matters: the vehicle block is the
   estimate of [B 54], which does not start from the nominal model;
4. the vehicle's thruster limits: per axis ``thruster_limit * U[1 - thruster_limit_spread, 1]``
   (N for X, Y, Z; N m for K, M, N); the joints are not limited. The uniform numbers are drawn
   whatever the spread (0 by default: every episode has the nominal ``thruster_limit``), so a
   spread changes no other draw.

The current of an episode is ``v_c(t) = (U + a sin(omega t)) [cos psi, sin psi, 0] + v_gm(t)``
(NED, m/s): the sinusoid of [B 98] (``a = 0.03`` m/s, ``omega = 0.5`` rad/s, phase 0) along the
drawn heading (:class:`EpisodeCurrent`, a function of each environment's time, so the RK4 stages
and restarted environments sample it like any other current). With the printed values
(``U = 0.3``, ``psi = 0``, no Gauss-Markov part) it is the current of ``uvms-robust``.

Thruster limits [choice]: the episode's drawn limits saturate the force the vehicle gets, per
axis, whatever asked for it (the analytic law plus an RL residual: ``UVMSWorld.set_force_limits``,
applied in the compiled loop every control period); the law's own output is limited at the
nominal ``thruster_limit`` (its ``tau_max``: what the controller knows of its thrusters).

Sensor noise: :meth:`UVMSDisturbance.measurement_noise` perturbs a state the way a measurement
would (Gaussian, standard deviations :data:`SENSOR_STD` times ``sensor_noise``, drawn per step):
position, attitude (a small rotation), body velocities, joint angles and rates. One measurement
is drawn per environment step and the RL policy observes it. By default the analytic law measures
the true state; with ``law_sensor_noise = True`` it sees the same measurement error, held over the
step's control periods (a navigation solution sampled at ``env_dt``;
``UVMSWorld.step(measurement_offset=)``). That variant is much harder for the residual policies
(README, issue 12: the velocity error flips the sign-like robust term of the printed law), so it
is opt-in; ``law_noise_fields`` picks which measurements reach the law with their error.

The law's navigation estimate [choice]: with ``law_estimate_time = T > 0`` the law does not see the
raw measurement but an estimate whose error is the measurement error low-passed over the
environment steps (:class:`LawEstimateError`), ``e_k = a e_(k-1) + (1 - a) z_k`` with
``a = exp(-env_dt / T)``, started at its stationary spread ``z_0 sqrt((1 - a) / (1 + a))``. This is
the error of an estimator with a motion model (position fixes fused with the vehicle's own
velocity and attitude sensors): the noise is averaged over about ``T`` and the estimate does not
lag the motion; its standard deviation is ``sqrt((1 - a) / (1 + a))`` of the measurement's (0.22
at ``T = 0.5 s``, ``env_dt = 0.05 s``). ``T = 0`` (default) hands the law the raw measurement.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..physics.current import Current
from ..physics.rotations import quat_multiply, quat_normalize
from ..physics.uvms_params import UVMSParams
from ..physics.uvms_state import UVMSState, field_columns, state_size
from ..physics.validation import reject_unknown
from .field_types import check_field_types, tuple_lists

Array = NDArray[np.float64]

__all__ = ["SENSOR_STD", "EpisodeCurrent", "EpisodeDraw", "LawEstimateError", "UVMSDisturbance"]

#: Standard deviations of the measurement noise at ``sensor_noise = 1`` [choice]: position (m),
#: attitude (rad, a rotation about a random axis), linear (m/s) and angular (rad/s) body
#: velocity, joint angles (rad) and joint rates (rad/s).
SENSOR_STD: dict[str, float] = {
    "position": 0.01,
    "attitude": 0.005,
    "linear_velocity": 0.01,
    "angular_velocity": 0.005,
    "q": 0.001,
    "q_dot": 0.005,
}


@dataclass(frozen=True)
class EpisodeDraw:
    """One episode's draws (see the module docstring): current speed (m/s) and heading (rad from
    north), the Gauss-Markov knots ``(K, 3)`` (m/s, NED), the controller's nominal model and the
    force limits ``(6 + n,)`` (N, N m; ``inf`` for the joints)."""

    speed: float
    heading: float
    gauss_markov: Array
    nominal: UVMSParams
    tau_max: Array


@dataclass(frozen=True)
class UVMSDisturbance:
    """Ranges of the per-episode draws of a disturbed UVMS scenario (module docstring).

    Attributes:
        current_speed: ``(low, high)`` of the mean current speed (m/s), ``0 <= low <= high``.
        current_heading: half-width of the heading around north (deg, in ``[0, 180]``).
        current_amplitude: amplitude ``a`` of the [B 98] sinusoid along the heading (m/s).
        current_omega: its angular frequency (rad/s).
        gauss_markov_sigma: stationary standard deviation of the Gauss-Markov part (m/s, NED).
        gauss_markov_time_constant: its correlation time (s).
        gauss_markov_knot_dt: spacing of its exact samples (s); linear in between.
        nominal_mismatch: ``m`` in ``[0, 1)``: the controller's nominal model per group x ``U[1 - m, 1 + m]``.
        thruster_limit: nominal per-axis limit of the vehicle ``(X, Y, Z, K, M, N)`` (N, N m).
        thruster_limit_spread: ``w`` in ``[0, 1)``: each episode's limit is ``thruster_limit * U[1 - w, 1]``.
        sensor_noise: multiplier of :data:`SENSOR_STD` (0: exact measurements).
        law_sensor_noise: whether the analytic law sees the measurement noise too (held over each
            environment step), not only the RL observation (default ``False``).
        law_estimate_time: time constant ``T`` (s) of the law's navigation estimate (module
            docstring, :class:`LawEstimateError`); 0 (default): the law sees the raw measurement.
        law_noise_fields: which measurements reach the law with their error (keys of
            :data:`SENSOR_STD`; default all); the others it measures exactly (e.g. an exact
            velocity sensor). Only with ``law_sensor_noise``.
    """

    current_speed: tuple[float, float] = (0.15, 0.45)
    current_heading: float = 45.0
    current_amplitude: float = 0.03
    current_omega: float = 0.5
    gauss_markov_sigma: tuple[float, float, float] = (0.03, 0.03, 0.01)
    gauss_markov_time_constant: float = 20.0
    gauss_markov_knot_dt: float = 0.25
    nominal_mismatch: float = 0.2
    thruster_limit: tuple[float, float, float, float, float, float] = (40.0, 40.0, 40.0, 15.0, 15.0, 15.0)
    thruster_limit_spread: float = 0.0
    sensor_noise: float = 1.0
    law_sensor_noise: bool = False
    law_estimate_time: float = 0.0
    law_noise_fields: tuple[str, ...] = tuple(SENSOR_STD)

    def __post_init__(self) -> None:
        tuple_lists(self)  # lists and arrays as tuples; a scalar where a vector goes is named below
        check_field_types(self, owner="UVMSDisturbance")
        o = "UVMSDisturbance"
        lo, hi = self.current_speed
        if not 0 <= lo <= hi:
            raise ValueError(f"{o}.current_speed: expected 0 <= low <= high, got {self.current_speed}")
        if not 0 <= self.current_heading <= 180:
            raise ValueError(f"{o}.current_heading: expected a half-width in [0, 180] deg, got {self.current_heading}")
        for name in ("current_amplitude", "current_omega", "sensor_noise", "law_estimate_time"):
            if getattr(self, name) < 0:
                raise ValueError(f"{o}.{name}: must be >= 0, got {getattr(self, name)}")
        if min(self.gauss_markov_sigma) < 0:
            raise ValueError(f"{o}.gauss_markov_sigma: must be >= 0, got {self.gauss_markov_sigma}")
        for name in ("gauss_markov_time_constant", "gauss_markov_knot_dt"):
            if getattr(self, name) <= 0:
                raise ValueError(f"{o}.{name}: must be positive, got {getattr(self, name)}")
        for name in ("nominal_mismatch", "thruster_limit_spread"):
            if not 0 <= getattr(self, name) < 1:
                raise ValueError(f"{o}.{name}: must be in [0, 1), got {getattr(self, name)}")
        bad = [f for f in self.law_noise_fields if f not in SENSOR_STD]
        if bad or not self.law_noise_fields or len(set(self.law_noise_fields)) < len(self.law_noise_fields):
            raise ValueError(f"{o}.law_noise_fields: expected distinct names among {list(SENSOR_STD)}, "
                             f"got {list(self.law_noise_fields)}")  # fmt: skip
        if min(self.thruster_limit) <= 0:
            raise ValueError(f"{o}.thruster_limit: expected six positive limits, got {self.thruster_limit}")

    @classmethod
    def coerce(cls, value: Any) -> UVMSDisturbance | None:
        """``None``, a :class:`UVMSDisturbance` or a mapping of its fields (unknown keys refused)."""
        if value is None or isinstance(value, cls):
            return value
        if isinstance(value, dict):
            reject_unknown("UVMSDisturbance", value, cls.__dataclass_fields__, what="fields")
            return cls(**value)
        raise ValueError(f"UVMSDisturbance: expected a mapping of its fields or None, got {value!r}")

    def to_dict(self) -> dict[str, Any]:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}

    # ------------------------------------------------------------------ draws
    def knots(self, duration: float) -> int:
        """Number of Gauss-Markov knots covering ``[0, duration]`` plus one RK4 stage."""
        return math.ceil(duration / self.gauss_markov_knot_dt) + 2

    def draw(self, rng: np.random.Generator, params: UVMSParams, duration: float) -> EpisodeDraw:
        """The draws of one episode, in the documented order, from ``rng``."""
        speed = float(rng.uniform(*self.current_speed))
        heading = float(np.deg2rad(rng.uniform(-self.current_heading, self.current_heading)))
        child = np.random.default_rng(int(rng.integers(2**63)))
        a = math.exp(-self.gauss_markov_knot_dt / self.gauss_markov_time_constant)
        sigma = np.asarray(self.gauss_markov_sigma)
        noise = child.standard_normal((self.knots(duration), 3))
        gm = np.empty_like(noise)
        gm[0] = sigma * noise[0]  # stationary start
        for k in range(1, gm.shape[0]):  # exact discretisation of dv = -v / T dt + noise
            gm[k] = a * gm[k - 1] + sigma * math.sqrt(1.0 - a * a) * noise[k]
        nominal = params.perturbed(rng, self.nominal_mismatch) if self.nominal_mismatch > 0 else params
        limit = np.asarray(self.thruster_limit) * rng.uniform(1.0 - self.thruster_limit_spread, 1.0, size=6)
        tau_max = np.concatenate((limit, np.full(params.n_dof - 6, np.inf)))
        return EpisodeDraw(speed, heading, gm, nominal, tau_max)

    def measurement_noise(self, params: UVMSParams, states: Array, rngs: list[np.random.Generator | None]) -> Array:
        """``states (B, 13 + 2 n)`` as measured: Gaussian noise (:data:`SENSOR_STD` x ``sensor_noise``)
        drawn from ``rngs[b]`` for every environment whose generator is not ``None`` (the others
        are returned exact). The attitude is rotated by ``exp(delta / 2)``, ``delta ~ N(0, s^2 I)``."""
        x = np.array(states, dtype=float)
        if self.sensor_noise == 0:
            return x
        n = params.n_links
        z = np.zeros((x.shape[0], 12 + 2 * n))
        for b, rng in enumerate(rngs):  # each environment's own generator, in order
            if rng is not None:
                z[b] = rng.standard_normal(12 + 2 * n)
        std = np.array([SENSOR_STD[k] for k in ("position", "attitude", "linear_velocity", "angular_velocity")])
        std = np.concatenate((np.repeat(std, 3), [SENSOR_STD["q"]] * n, [SENSOR_STD["q_dot"]] * n))
        z *= self.sensor_noise * std
        view = UVMSState.of(params, x)
        view.position[...] += z[:, :3]
        dq = np.concatenate((np.ones((x.shape[0], 1)), 0.5 * z[:, 3:6]), axis=-1)
        view.quaternion[...] = quat_normalize(quat_multiply(view.quaternion, dq))
        view.linear_velocity[...] += z[:, 6:9]
        view.angular_velocity[...] += z[:, 9:12]
        view.q[...] += z[:, 12 : 12 + n]
        view.q_dot[...] += z[:, 12 + n :]
        exact = np.array([rng is None for rng in rngs])
        x[exact] = np.asarray(states, dtype=float)[exact]
        return x

    def describe(self) -> list[str]:
        """What is drawn, in words (``shoal-eval --list``)."""
        lo, hi = self.current_speed
        out = [f"current: speed U[{lo:g}, {hi:g}] m/s, heading within +/- {self.current_heading:g} deg of north, "
               f"+ {self.current_amplitude:g} sin({self.current_omega:g} t) m/s [B 98] + Gauss-Markov "
               f"(sigma {list(self.gauss_markov_sigma)} m/s, T {self.gauss_markov_time_constant:g} s)"]  # fmt: skip
        if self.nominal_mismatch > 0:
            m = self.nominal_mismatch
            out.append(f"controller's nominal model: each parameter group x U[{1 - m:g}, {1 + m:g}] (not the plant)")
        w = self.thruster_limit_spread
        spread = f" x U[{1 - w:g}, 1] per axis" if w else " (the same every episode)"
        out.append(f"vehicle force limits {list(self.thruster_limit)} N / N m{spread}")
        if self.sensor_noise > 0:
            seen = "the RL observation and the law" if self.law_sensor_noise else "the RL observation only"
            if self.law_sensor_noise and set(self.law_noise_fields) != set(SENSOR_STD):
                seen += f" (the law: {', '.join(self.law_noise_fields)} only)"
            if self.law_sensor_noise and self.law_estimate_time > 0:
                seen += f" (through an estimate averaging over {self.law_estimate_time:g} s)"
            out.append(f"measurement noise x {self.sensor_noise:g}, drawn per step, seen by {seen}")
        return out

    def law_estimator(self, env_dt: float, n_envs: int, n_links: int) -> LawEstimateError | None:
        """What the law's measurement error is made of for ``n_envs`` environments of an arm of
        ``n_links`` stepped every ``env_dt`` s, or ``None`` when the law measures the true state."""
        if not (self.law_sensor_noise and self.sensor_noise > 0):
            return None
        columns = None
        if set(self.law_noise_fields) != set(SENSOR_STD):
            layout = _state_groups(n_links)
            columns = np.zeros(state_size(n_links), dtype=bool)
            for name in self.law_noise_fields:
                columns[layout[name]] = True
        return LawEstimateError(self.law_estimate_time, env_dt, n_envs, columns)


def _state_groups(n_links: int) -> dict[str, slice]:
    """The state columns of each :data:`SENSOR_STD` measurement (``attitude``: the quaternion)."""
    cols = field_columns(n_links)
    return {name: cols["quaternion" if name == "attitude" else name] for name in SENSOR_STD}


class LawEstimateError:
    """The error of the law's navigation estimate, per environment (module docstring): the
    measurement error ``z_k`` of each environment step, low-passed with time constant ``T``.

    ``T = 0`` passes ``z_k`` through; ``columns`` (state columns, bool) keeps the error of those
    only (``law_noise_fields``), the others measured exactly. Call :meth:`restart` for the environments that begin an
    episode (their next error starts at the stationary spread), then :meth:`__call__` once per
    environment step with every environment's measurement error.
    """

    def __init__(self, time_constant: float, env_dt: float, n_envs: int, columns: Array | None = None) -> None:
        if not (math.isfinite(time_constant) and time_constant >= 0):
            raise ValueError(f"LawEstimateError.time_constant: must be finite and >= 0 s, got {time_constant}")
        if not (math.isfinite(env_dt) and env_dt > 0):
            raise ValueError(f"LawEstimateError.env_dt: must be positive, got {env_dt}")
        self.decay = math.exp(-env_dt / time_constant) if time_constant > 0 else 0.0
        self.start_scale = math.sqrt((1.0 - self.decay) / (1.0 + self.decay))
        self.error: Array | None = None
        self.fresh = np.ones(n_envs, dtype=bool)
        #: the state columns whose error reaches the law (``None``: all)
        self.columns = None if columns is None else np.asarray(columns, dtype=bool)

    def restart(self, mask: Array | None = None) -> None:
        """The environments of ``mask`` (default all) begin an episode."""
        self.fresh[slice(None) if mask is None else np.asarray(mask, dtype=bool)] = True

    def __call__(self, measurement_error: Array) -> Array:
        """The estimate's error ``(B, 13 + 2 n)`` after this step's ``measurement_error`` (state units)."""
        z = np.asarray(measurement_error, dtype=float)
        if self.columns is not None:
            z = np.where(self.columns, z, 0.0)
        if self.error is None or self.decay == 0.0:
            e = z * self.start_scale
        else:
            a = self.decay
            e = np.where(self.fresh[:, None], z * self.start_scale, a * self.error + (1.0 - a) * z)
        self.fresh[:] = False
        self.error = e
        return e


class EpisodeCurrent(Current):
    """The current of ``B`` environments, one drawn episode each (module docstring).

    ``current(t)`` takes a float (all environments at ``t``) or per-environment times ``(B,)``
    / ``(B, 1)`` (s since each environment's reset) and returns ``(v_c, v_c_dot)`` ``(B, 3)``
    (NED, m/s, m/s^2). Rows are set by :meth:`set_envs`; before that every row is still water.
    """

    def __init__(self, spec: UVMSDisturbance, n_envs: int, duration: float) -> None:
        self.spec = spec
        self.n_envs = int(n_envs)
        self.duration = float(duration)
        self.mean = np.zeros((self.n_envs, 1))
        self.direction = np.zeros((self.n_envs, 3))
        self.gauss_markov = np.zeros((self.n_envs, spec.knots(duration), 3))

    def set_envs(self, env_ids: Any, draws: list[EpisodeDraw]) -> None:
        """Give the environments ``env_ids`` the currents of ``draws`` (in order)."""
        for b, d in zip(np.atleast_1d(np.asarray(env_ids, dtype=int)), draws, strict=True):
            self.mean[b, 0] = d.speed
            self.direction[b] = (math.cos(d.heading), math.sin(d.heading), 0.0)
            self.gauss_markov[b] = d.gauss_markov

    def __call__(self, t: Any) -> tuple[Array, Array]:
        """``(v_c, v_c_dot)`` at ``t``: a float (every environment at ``t``), ``(B,)`` / ``(B, 1)``
        (one time per environment) give ``(B, 3)``; ``(B k,)`` / ``(B k, 1)`` times in environment-major
        order (``k`` per environment, as :class:`~shoal.envs.uvms_world.UVMSWorld` samples a step's
        periods) give ``(B k, 3)``; ``(B, k)`` gives ``(B, k, 3)``."""
        t = np.asarray(t, dtype=float)
        if t.ndim == 0:
            t = np.full(self.n_envs, float(t))
        column = t.ndim == 1 or (t.ndim == 2 and t.shape[1] == 1)
        if not (column or t.ndim == 2) or t.shape[0] % self.n_envs or (not column and t.shape[0] != self.n_envs):
            raise ValueError(f"EpisodeCurrent: expected a float, times (B k,) / (B k, 1) or (B, k) with B = "
                             f"{self.n_envs}, got shape {t.shape}")  # fmt: skip
        many = not column
        tt = t.reshape(self.n_envs, -1)  # (B, k), environment-major
        sp = self.spec
        arg = (sp.current_omega * tt)[..., None]  # (B, k, 1)
        direction = self.direction[:, None, :]
        v = (self.mean[:, None, :] + sp.current_amplitude * np.sin(arg)) * direction
        vd = sp.current_amplitude * sp.current_omega * np.cos(arg) * direction
        h = sp.gauss_markov_knot_dt
        last = self.gauss_markov.shape[1] - 1
        u = np.clip(tt / h, 0.0, float(last))
        k = np.minimum(np.floor(u).astype(int), last - 1)
        frac = (u - k)[..., None]
        rows = np.arange(self.n_envs)[:, None]
        g0, g1 = self.gauss_markov[rows, k], self.gauss_markov[rows, k + 1]
        slope = np.where((tt < last * h)[..., None], (g1 - g0) / h, 0.0)
        v, vd = v + g0 + frac * (g1 - g0), vd + slope
        return (v, vd) if many else (v.reshape(-1, 3), vd.reshape(-1, 3))
