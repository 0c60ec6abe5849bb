"""``union_boundary_v0``: the multi-AUV union-of-boundaries task as a PettingZoo env.

Agents ``auv_0 .. auv_{N-1}`` each control one vehicle of a
:class:`~shoal.envs.world.MultiAUVWorld` (``n_envs = 1``) by a normalised generalised
force. Observations, actions, rewards and episode ends are those of
:class:`~shoal.envs.union_boundary_core.UnionBoundaryCore` (its module docstring lists
every observation field and reward term)::

    from shoal.envs import union_boundary_v0
    env = union_boundary_v0.parallel_env(scenario="ismail2012", residual=True, duration=10.0)
    obs, infos = env.reset(seed=0)
    while env.agents:
        obs, rew, term, trunc, infos = env.step({a: env.action_space(a).sample() for a in env.agents})

``raw_env(**kw)`` is its AEC form without wrappers (an ``AECEnv``, as PettingZoo's own envs have it);
``env(**kw)`` the AEC form through ``parallel_to_aec``, which adds PettingZoo's order-enforcing
wrapper. Keyword
arguments that are not the env's own are scenario overrides (``duration=10.0``,
``model_mismatch=0.3``, ...), validated by
:func:`~shoal.envs.tasks.scenarios.get_scenario` (unknown names raise ``ValueError``).

Per-agent infos: ``reward_terms`` (they sum to the reward), ``union_potential`` (raw
``P_T``), ``on_boundary``, ``collisions``, ``clipped_actions`` (action components
outside ``[-1, 1]`` clipped this step), ``termination_reason`` and ``steps``. With
``info_level="numeric"`` the infos hold only fixed numeric entries with the same keys at
reset and at every step (:func:`~shoal.envs.infos.numeric_keys`), which TorchRL's
``PettingZooWrapper`` needs.
Bad input raises ``ValueError`` naming the agent (non-finite action, wrong shape,
missing or unknown agent key); stepping after the episode ended raises ``RuntimeError``.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from pettingzoo import AECEnv, ParallelEnv
from pettingzoo.utils.conversions import parallel_to_aec, parallel_to_aec_wrapper

from .frontend import check_reset_options, real_array
from .infos import check_info_level, numeric_infos
from .rendering import RenderingMixin, UnionBoundaryRenderer
from .tasks.scenarios import Scenario
from .union_boundary_core import UnionBoundaryCore, split_kwargs, world_seed

__all__ = ["UnionBoundaryEnv", "env", "parallel_env", "raw_env"]


class UnionBoundaryEnv(RenderingMixin, ParallelEnv):
    """PettingZoo ``ParallelEnv`` of the union-boundary task (one world, ``N`` agents).

    Args:
        scenario: registered scenario name or :class:`Scenario`.
        render_mode: ``None``, ``"human"`` or ``"rgb_array"``.
        reward: ``"shaped"`` (potential-based shaping) or ``"dense"``.
        team_reward: every agent gets the mean reward.
        residual: actions are residuals on top of ``residual_controller``.
        residual_controller: ``"adaptive"``, ``"pd"`` or ``"oracle"``.
        residual_scale: residual action scale (fraction of ``tau_max``).
        terminate_on_collision: end the episode on a collision.
        max_cycles: horizon in steps (default ``scenario.max_steps``).
        info_level: ``"full"`` (the infos of the module docstring) or ``"numeric"``
            (fixed numeric entries only, the same keys at reset and every step, for
            clients such as TorchRL; :func:`~shoal.envs.infos.numeric_keys`).
        **kwargs: reward parameters of the core (``gamma``, ``p0``, ``on_boundary_bonus``,
            ``effort_weight``, ``collision_penalty``, ``max_offset``, ``n_neighbours``);
            anything else is a scenario override.
    """

    metadata: ClassVar[dict[str, Any]] = {
        "render_modes": ["human", "rgb_array"],
        "render_fps": 20,
        "name": "union_boundary_v0",
        "is_parallelizable": True,
    }

    def __init__(
        self,
        scenario: str | Scenario = "ismail2012",
        render_mode: str | None = None,
        reward: str = "shaped",
        team_reward: bool = False,
        residual: bool = False,
        residual_controller: str = "adaptive",
        residual_scale: float = 0.3,
        terminate_on_collision: bool = False,
        max_cycles: int | None = None,
        info_level: str = "full",
        **kwargs: Any,
    ) -> None:
        self.info_level = check_info_level(info_level)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode: expected one of {self.metadata['render_modes']} or None, got {render_mode!r}"
            )
        core_kwargs, overrides = split_kwargs(kwargs)
        self.core = UnionBoundaryCore(
            scenario,
            1,
            overrides,
            reward=reward,
            team_reward=team_reward,
            residual=residual,
            residual_controller=residual_controller,
            residual_scale=residual_scale,
            terminate_on_collision=terminate_on_collision,
            max_cycles=max_cycles,
            **core_kwargs,
        )
        self.scenario = self.core.scenario
        self.render_mode = render_mode
        self.metadata = dict(self.metadata, render_fps=max(1, round(1.0 / self.scenario.dt)))
        self.possible_agents = [f"auv_{i}" for i in range(self.core.n_vehicles)]
        self.agents: list[str] = []
        self._index = {a: i for i, a in enumerate(self.possible_agents)}
        self._action_space = spaces.Box(-1.0, 1.0, (6,), np.float32)
        self._observation_space = spaces.Box(self.core.obs_low, self.core.obs_high, dtype=np.float32)
        n = self.core.n_vehicles
        self.state_space = spaces.Box(np.tile(self.core.obs_low, n), np.tile(self.core.obs_high, n), dtype=np.float32)
        self._np_random: np.random.Generator | None = None
        self._np_random_seed: int | None = None
        self._renderer: UnionBoundaryRenderer | None = None

    # ------------------------------------------------------------------ spaces
    # the same object every call, as PettingZoo asks, without its lru_cache idiom (which keeps the env alive)
    def observation_space(self, agent: str) -> spaces.Box:
        self._check_agent(agent)
        return self._observation_space

    def action_space(self, agent: str) -> spaces.Box:
        self._check_agent(agent)
        return self._action_space

    def _check_agent(self, agent: str) -> int:
        try:
            return self._index[agent]
        except (KeyError, TypeError):
            raise ValueError(f"unknown agent {agent!r}; agents are {self.possible_agents}") from None

    @property
    def max_cycles(self) -> int | None:
        return self.core.max_cycles

    @max_cycles.setter
    def max_cycles(self, value: int | None) -> None:
        self.core.max_cycles = value

    @property
    def np_random(self) -> np.random.Generator:
        if self._np_random is None:
            self._np_random, self._np_random_seed = seeding.np_random()
        return self._np_random

    @property
    def world(self):
        """The underlying :class:`~shoal.envs.world.MultiAUVWorld` (``n_envs = 1``)."""
        return self.core.world

    # ------------------------------------------------------------------ API
    def reset(
        self, seed: int | None = None, options: dict | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, dict]]:
        """Start an episode; ``seed`` seeds the world (``world.reset([seed])``), no seed
        continues the world's generator (the first unseeded reset draws one). ``options``:
        ``None`` or a dict, whose keys are not read (:func:`~.frontend.check_reset_options`)."""
        check_reset_options(options, type(self).__name__)
        if seed is not None or self._np_random is None:
            self._np_random, self._np_random_seed = seeding.np_random(seed)
        obs = self.core.reset([world_seed(seed, self.np_random, self.core.started)])
        self.agents = list(self.possible_agents)
        self._render_reset()
        if self.render_mode == "human":
            self.render()
        observations = {a: obs[0, i] for i, a in enumerate(self.agents)}
        infos = {a: self.core.reset_info(0, i, self.info_level) for i, a in enumerate(self.agents)}
        return observations, infos

    def step(self, actions: dict[str, Any]):
        if not self.agents:
            raise RuntimeError("step() called after the episode ended (or before reset()); call reset()")
        if not isinstance(actions, dict):
            raise ValueError(f"actions: expected a dict agent -> action, got {type(actions).__name__}")
        unknown = [a for a in actions if a not in self._index]
        if unknown:
            raise ValueError(f"actions: unknown agent(s) {unknown}; agents are {self.agents}")
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValueError(f"actions: missing action for agent(s) {missing}")
        batch = np.zeros((1, self.core.n_vehicles, 6))
        for agent, action in actions.items():
            a = real_array(action, f"action for agent {agent}")
            if a.shape != (6,):
                raise ValueError(f"action for agent {agent}: expected shape (6,), got {a.shape}")
            batch[0, self._index[agent]] = a
        if not np.isfinite(batch).all():
            agent = next(a for a in actions if not np.isfinite(batch[0, self._index[a]]).all())
            raise ValueError(f"action for agent {agent}: contains non-finite values {batch[0, self._index[agent]]}")
        out = self.core.step(batch)
        agents = self.agents  # all agents act until the episode ends, in index order
        obs, reward = out.obs[0], out.reward[0].tolist()
        per_agent = (
            numeric_infos(out, self.core.info_keys)[0] if self.info_level == "numeric" else out.agent_infos()[0]
        )
        observations = {a: obs[i] for i, a in enumerate(agents)}
        rewards = dict(zip(agents, reward, strict=True))
        terminated, truncated = bool(out.terminated[0]), bool(out.truncated[0])
        terminations = dict.fromkeys(agents, terminated)
        truncations = dict.fromkeys(agents, truncated)
        infos = dict(zip(agents, per_agent, strict=True))
        if terminated or truncated:
            self.agents = []
        self._render_step()
        return observations, rewards, terminations, truncations, infos

    def state(self) -> np.ndarray:
        """Global state (``state_space``): every agent's observation, concatenated."""
        if not self.core.started:
            raise RuntimeError("UnionBoundaryEnv: state() called before reset()")
        return self.core.state(0)


def raw_env(**kwargs: Any) -> AECEnv:
    """The AEC env without wrappers, as in PettingZoo's own envs (whose ``raw_env`` is an ``AECEnv``,
    and ``env()`` that env wrapped): the parallel env through ``parallel_to_aec_wrapper``."""
    return parallel_to_aec_wrapper(UnionBoundaryEnv(**kwargs))


def parallel_env(**kwargs: Any) -> UnionBoundaryEnv:
    """The ``ParallelEnv`` (same arguments as :class:`UnionBoundaryEnv`)."""
    return UnionBoundaryEnv(**kwargs)


def env(**kwargs: Any):
    """The AEC form: ``parallel_to_aec`` (which adds PettingZoo's ``OrderEnforcingWrapper``).
    No ``ClipOutOfBoundsWrapper``: the env clips finite out-of-range actions itself and
    counts them in ``info["clipped_actions"]`` (and rejects non-finite ones)."""
    return parallel_to_aec(UnionBoundaryEnv(**kwargs))
