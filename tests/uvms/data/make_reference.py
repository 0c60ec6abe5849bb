"""Regenerate ``uvms_reference.npz``: UVMS runs recorded before the issue-11 restructuring.

Run from the repository root: ``.venv/bin/python tests/uvms/data/make_reference.py``.
Contents (recorded every ``env_dt`` = 0.05 s by ``simulate_uvms``):

* ``sim1_10s__<key>``: a 10 s ``uvms-sim1`` run (manipulability sub-task, adaptive law);
* ``<scenario>__<policy>__<key>``: a 0.25 s run of every UVMS evaluation scenario and policy;
* ``env__obs`` / ``env__reward``: 4 steps of ``UVMSSubRegionEnv`` with fixed residual actions.

Keys: ``vehicle_position``, ``quaternion``, ``q``, ``tau``, ``manipulability``, ``e0``.
The test ``tests/uvms/test_uvms_reference.py`` asserts the current code agrees to 1e-9. (Written by
the code of commit aacb37e, before issue 11; rerunning it now rewrites the reference with the new code.)
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from shoal.baselines import uvms_rollout
from shoal.envs.tasks.scenarios import get_scenario, list_scenarios
from shoal.envs.uvms_sim import simulate_uvms

KEYS = ("vehicle_position", "quaternion", "q", "tau", "manipulability", "e0")
OUT = Path(__file__).with_name("uvms_reference.npz")


def record(scenario, duration, overrides):
    rec = simulate_uvms(scenario, duration=duration, controller_overrides=overrides)
    return {k: rec[k] for k in KEYS}


def main() -> None:
    data: dict[str, np.ndarray] = {}
    sc = get_scenario("uvms-sim1")
    for k, v in record(sc, 10.0, {}).items():
        data[f"sim1_10s__{k}"] = v
    for name in list_scenarios("uvms"):
        sc = get_scenario(name)
        for pol, (over, _) in uvms_rollout.UVMS_POLICIES.items():
            over = dict(over)
            if over.get("current") == "measured":
                over["current"] = sc.current
            for k, v in record(sc, 0.25, over).items():
                data[f"{name}__{pol}__{k}"] = v
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from test_uvms_reference import env_record  # the same 4 env steps the test replays

    data["env__obs"], data["env__reward"] = env_record()
    np.savez_compressed(OUT, **data)
    print(f"wrote {OUT} ({OUT.stat().st_size} bytes, {len(data)} arrays)")


if __name__ == "__main__":
    main()
