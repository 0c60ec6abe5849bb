"""The ``info`` dicts of the UVMS envs, at the levels the AUV envs have (:mod:`.infos`).

* ``"full"`` (default): ``t`` (s), ``reward_terms`` (nested, adding up to the reward), ``P_v`` and
  ``P_m`` (the vehicle's and end-effector's sub-region potentials), ``vehicle_distance`` (m, from the
  moving centre), ``diverged``, ``clipped_actions``, ``clipped_observations`` and ``tau`` (the
  generalised force applied, N and N m). At reset only ``t`` and ``clipped_observations``.
* ``"numeric"``: the same keys at reset and at every step, each a float32 numpy scalar
  (:data:`UVMS_NUMERIC_KEYS`; the reward terms flat as ``reward_<term>``, ``diverged`` 0/1, no
  ``tau``): what TorchRL's info readers need.
* ``"minimal"`` (the vector envs): none (training), only the autoreset keys.
"""

from __future__ import annotations

from typing import Any

import numpy as np

#: Names of ``info["reward_terms"]``, in the order they are added up.
REWARD_TERMS = ("region", "inside", "margin", "effort", "attitude", "termination")

#: The keys of a ``"numeric"`` info, the same at reset and at every step.
UVMS_NUMERIC_KEYS = (
    "t", "P_v", "P_m", "vehicle_distance", "diverged", "clipped_actions", "clipped_observations",
    *(f"reward_{k}" for k in REWARD_TERMS),
)  # fmt: skip


def uvms_step_info(core: Any, res: dict[str, Any], b: int, level: str = "full") -> dict[str, Any]:
    """Environment ``b``'s step info from :meth:`~shoal.envs.uvms_core.UVMSCore.step`'s results."""
    if level == "minimal":
        return {}
    if level == "numeric":
        values = {
            "t": core.world.t[b], "P_v": res["P_v"][b], "P_m": res["P_m"][b],
            "vehicle_distance": res["vehicle_distance"][b], "diverged": res["diverged"][b],
            "clipped_actions": res["clipped_actions"][b], "clipped_observations": res["clipped_observations"][b],
            **{f"reward_{k}": v[b] for k, v in res["reward_terms"].items()},
        }  # fmt: skip
        return {k: np.float32(values[k]) for k in UVMS_NUMERIC_KEYS}
    return {
        "t": float(core.world.t[b]),
        "reward_terms": {k: float(v[b]) for k, v in res["reward_terms"].items()},
        "P_v": float(res["P_v"][b]),
        "P_m": float(res["P_m"][b]),
        "vehicle_distance": float(res["vehicle_distance"][b]),
        "diverged": bool(res["diverged"][b]),
        "clipped_actions": int(res["clipped_actions"][b]),
        "clipped_observations": int(res["clipped_observations"][b]),
        "tau": res["tau"][b].copy(),
    }


def uvms_reset_info(clipped_observations: int, level: str = "full") -> dict[str, Any]:
    """The info of a reset whose observation had ``clipped_observations`` entries clipped."""
    if level == "minimal":
        return {}
    if level == "numeric":
        info = {k: np.float32(0.0) for k in UVMS_NUMERIC_KEYS}
        info["clipped_observations"] = np.float32(clipped_observations)
        return info
    return {"t": 0.0, "clipped_observations": int(clipped_observations)}
