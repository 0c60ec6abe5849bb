"""The UVMS scenarios of the one scenario registry: names, options and ``--set`` overrides validated.

:func:`shoal.envs.tasks.scenarios.get_scenario` and :func:`~shoal.envs.tasks.scenarios.list_scenarios`
serve these next to the multi-AUV scenarios; this module holds the UVMS table and turns a name
plus overrides into a :class:`~.uvms_scenarios.UVMSScenario` (built by :func:`~.uvms_scenarios.make_uvms_scenario`,
``MATH.md`` section 6):

* ``uvms-sim1``: simulation 1 with the manipulability sub-task ``H = det(J J^T)`` [B 91];
* ``uvms-sim1-nosubtask``: simulation 1 without sub-task (``z = 0``);
* ``uvms-sim2`` / ``uvms-sim2-nosubtask``: the moving vehicle sphere of [B 94];
* ``uvms-robust``: current [B 98], two sub-regions each, two sub-tasks [B 99];
* ``uvms-robust-disturbed``: ``uvms-robust`` with current, nominal model, force limits and
  sensor noise drawn per episode from the seed (:mod:`.uvms_randomization`).

Overrides (keywords of ``get_scenario``, or ``--set KEY=VALUE``; :data:`UVMS_OVERRIDES`, checked
before anything runs): ``duration``, ``control_dt``, ``env_dt`` (s), ``integrator`` (``"rk4"`` or
``"semi-implicit-euler"``, :data:`~.uvms_scenarios.PLANT_INTEGRATORS`), ``k_sub``, ``manipulability`` (sim
scenarios), ``divide_by_gain`` (robust scenarios) and ``p0`` (the vehicle's start position, NED m, a
JSON list of three: ``p0=[2.7,0,-1.6]`` starts it 0.5 m north of the printed start) shape the scenario,
as does ``residual_start`` (s, >= 0: when a residual policy of ``shoal-eval`` starts to act,
:class:`~.uvms_scenarios.UVMSScenario`);
``robust_sign``, ``sigma_r``, ``rho``,
``robust_delta``, ``phi0_scale`` (robust scenarios) go to the scenario's ``controller_overrides`` (they
win over a policy's choices); ``model_mismatch`` (the relative spread of a plant drawn by
``UVMSParams.perturbed`` from the episode seed; 0, the default, simulates the nominal plant and every
seed gives the same run) becomes the scenario's ``model_mismatch``. ``uvms-robust-disturbed`` also takes
``disturbance`` (a :class:`~.uvms_randomization.UVMSDisturbance` or a mapping of its fields) and every
field of it on its own (``current_speed=[0.2,0.4]``,
``current_heading``, ``nominal_mismatch`` (the *controller's* model; ``model_mismatch`` is the plant's),
``thruster_limit``, ``sensor_noise``, ...; vectors as JSON lists). An unknown key raises
:class:`~shoal.envs.physics.validation.UnknownKeywordError` (a ``TypeError`` and ``ValueError``) listing
the valid ones; a non-number, a non-finite or out-of-range value a ``ValueError`` naming it.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import fields, replace
from typing import Any

from ..physics.validation import real_number, reject_unknown
from .field_types import parse_bool
from .uvms_randomization import UVMSDisturbance
from .uvms_scenarios import PLANT_INTEGRATORS, UVMSScenario, make_uvms_scenario

__all__ = ["UVMS_OVERRIDES", "UVMS_SCENARIO_TABLE", "build_uvms_scenario"]

#: The UVMS scenarios: name -> (``make_uvms_scenario`` name, options, description).
UVMS_SCENARIO_TABLE: dict[str, tuple[str, dict[str, Any], str]] = {
    "uvms-sim1": ("uvms-sim1", {"manipulability": True}, "[B sec. 7] simulation 1, manipulability sub-task [B 91]"),
    "uvms-sim1-nosubtask": ("uvms-sim1", {"manipulability": False}, "[B sec. 7] simulation 1, no sub-task"),
    "uvms-sim2": ("uvms-sim2", {"manipulability": True}, "[B sec. 7] simulation 2 (moving sphere [B 94]), sub-task"),
    "uvms-sim2-nosubtask": ("uvms-sim2", {"manipulability": False}, "[B sec. 7] simulation 2, no sub-task"),
    "uvms-robust": ("uvms-robust", {}, "[B sec. 7] current [B 98], two sub-regions, two sub-tasks [B 99]"),
    "uvms-robust-disturbed": ("uvms-robust-disturbed", {}, "uvms-robust with current (speed, heading, [B 98] "
                              "sinusoid, Gauss-Markov), nominal model, force limits, sensor noise drawn per episode"),
}


_SIM_KEYS = ("duration", "control_dt", "env_dt", "integrator", "k_sub", "manipulability", "p0", "residual_start")
_ROBUST_KEYS = ("duration", "control_dt", "env_dt", "integrator", "k_sub", "divide_by_gain", "robust_sign", "sigma_r",
                "rho", "robust_delta", "phi0_scale", "p0", "residual_start")  # fmt: skip
#: Valid ``--set`` keys per base scenario (``model_mismatch`` is valid for all).
UVMS_OVERRIDES: dict[str, tuple[str, ...]] = {
    "uvms-sim1": _SIM_KEYS,
    "uvms-sim2": _SIM_KEYS,
    "uvms-robust": _ROBUST_KEYS,
    "uvms-robust-disturbed": (*_ROBUST_KEYS, "disturbance", *(f.name for f in fields(UVMSDisturbance))),
}
_DISTURBANCE_KEYS = tuple(f.name for f in fields(UVMSDisturbance))
_BOOL_KEYS = ("manipulability", "divide_by_gain")
_CONTROLLER_KEYS = ("robust_sign", "sigma_r", "rho", "robust_delta", "phi0_scale")


def _start_position(value: Any) -> tuple[float, float, float]:
    """``p0``: three finite numbers (NED, m), given as a sequence or a JSON list."""
    if isinstance(value, str):
        try:
            value = json.loads(value)
        except json.JSONDecodeError:
            raise ValueError(f"--set p0: cannot parse {value!r} (a JSON list of three numbers, m)") from None
    if isinstance(value, str | bytes) or not hasattr(value, "__len__") or len(value) != 3:
        raise ValueError(f"--set p0: expected three numbers (north, east, down; m), got {value!r}")
    return tuple(real_number("", f"--set p0[{i}]", v) for i, v in enumerate(value))  # type: ignore[return-value]


def _parse_value(key: str, value: Any) -> Any:
    if key == "p0":
        return _start_position(value)
    if key == "integrator":
        if value not in PLANT_INTEGRATORS:
            raise ValueError(f"--set integrator: expected one of {PLANT_INTEGRATORS}, got {value!r}")
        return value
    if key in _DISTURBANCE_KEYS and isinstance(value, str):
        try:
            return json.loads(value)
        except json.JSONDecodeError:
            raise ValueError(f"--set {key}: cannot parse {value!r} (a number, or a JSON list for vectors)") from None
    if key in _DISTURBANCE_KEYS:
        return value
    if key in _BOOL_KEYS:
        return parse_bool(value, f"--set {key}")
    if isinstance(value, str):  # a --set value: a JSON number
        try:
            value = json.loads(value)
        except json.JSONDecodeError:
            raise ValueError(f"--set {key}: cannot parse {value!r} (a number)") from None
    return real_number("", f"--set {key}", value)


def _split_overrides(base: str, name: str, overrides: Mapping[str, Any] | None) -> tuple[dict, dict, float]:
    """``(scenario options, controller overrides, model_mismatch)`` from ``--set`` values."""
    valid = UVMS_OVERRIDES[base]
    opts: dict[str, Any] = {}
    ctrl: dict[str, Any] = {}
    drawn: dict[str, Any] = {}
    mismatch = 0.0
    for key, value in (overrides or {}).items():
        if key == "model_mismatch":
            if base == "uvms-robust-disturbed":
                raise ValueError("--set model_mismatch: uvms-robust-disturbed draws the controller's nominal model "
                                 "per episode (--set nominal_mismatch=...); a perturbed plant is not combined with it")
            mismatch = _parse_value(key, value)
            if not 0.0 <= mismatch < 1.0:
                raise ValueError(f"--set model_mismatch: expected 0 <= value < 1, got {value!r}")
            continue
        reject_unknown(f"get_scenario({name!r})", [key], [*valid, "model_mismatch"], what="keys")
        if key == "disturbance":  # a UVMSDisturbance or a mapping of its fields (coerced and validated by it)
            opts["disturbance"] = UVMSDisturbance.coerce(value)
            continue
        v = _parse_value(key, value)
        if key in _DISTURBANCE_KEYS:
            drawn[key] = v
            continue
        if key in ("duration", "control_dt", "env_dt", "sigma_r") and v <= 0:
            raise ValueError(f"--set {key}: must be positive, got {value!r}")
        if key == "residual_start" and v < 0:
            raise ValueError(f"--set residual_start: must be >= 0 (s), got {value!r}")
        if key == "robust_sign" and v not in (-1.0, 1.0):
            raise ValueError(f"--set robust_sign: expected -1 or +1, got {value!r}")
        (ctrl if key in _CONTROLLER_KEYS else opts)[key] = v
    if drawn:  # validated (types, ranges) by the dataclass, naming the field
        opts["disturbance"] = replace(opts.get("disturbance") or UVMSDisturbance(), **drawn)
    return opts, ctrl, mismatch


def build_uvms_scenario(name: str, overrides: Mapping[str, Any] | None = None) -> UVMSScenario:
    """The registered UVMS scenario ``name`` with ``overrides`` (module docstring) applied: the shaping
    keys rebuild it, the controller keys go to ``controller_overrides``, ``model_mismatch`` to its field."""
    if name not in UVMS_SCENARIO_TABLE:
        raise ValueError(f"unknown UVMS scenario {name!r}; known UVMS scenarios: {list(UVMS_SCENARIO_TABLE)}")
    base, options, description = UVMS_SCENARIO_TABLE[name]
    opts, ctrl, mismatch = _split_overrides(base, name, overrides)
    merged = {**options, **opts}
    if "control_dt" in merged:  # keep env_dt a multiple of control_dt
        merged.setdefault("env_dt", 0.05)
    start, integrator = merged.pop("p0", None), merged.pop("integrator", "rk4")
    residual_start = merged.pop("residual_start", 0.0)
    sc = make_uvms_scenario(base, **merged)
    if start is not None:
        sc = replace(sc, p0=start)
    return replace(sc, name=name, description=description, controller_overrides=ctrl, model_mismatch=mismatch,
                   integrator=integrator, residual_start=residual_start)
