"""Run by ``test_ray_cluster.py`` in a fresh process (one Ray session per process): a
two-node Ray cluster on this machine (``ray.cluster_utils.Cluster``, one CPU per node)
and shoal's Ray backends against its address. Prints one ``RESULT {json}`` line.

    python cluster_check.py eval OUT_DIR    # evaluation grid as Ray tasks on both nodes
    python cluster_check.py rllib OUT_DIR   # shoal-train --backend rllib --address, then
                                            # shoal-eval --backend ray --address of its checkpoint
"""

from __future__ import annotations

import json
import sys
from collections.abc import Callable
from pathlib import Path

import ray
from ray.cluster_utils import Cluster

from shoal.baselines import ray_backend
from shoal.baselines.evaluate import main as eval_main
from shoal.baselines.rollout import ZeroController
from shoal.train.cli import main as train_main

#: The grid both sides evaluate (``evaluate.run`` keywords).
GRID = {"scenario": "ismail2012", "episodes": 2, "seed": 5, "overrides": {"duration": 1.0}, "plots": False}
TRAIN = ["--backend", "rllib", "--algo", "ppo", "--env", "union-boundary", "--scenario", "ismail2012",
         "--timesteps", "80", "--n-envs", "1", "--no-progress", "--set", "n_env_runners=2",
         "--set", "env_kwargs.duration=1.0", "--set", "eval.episodes=1",
         "--set", "hyperparams.train_batch_size_per_learner=80", "--set", "hyperparams.minibatch_size=40",
         "--set", "hyperparams.num_epochs=1", "--set", "model.fcnet_hiddens=[8,8]"]  # fmt: skip


class NodeProbe(ZeroController):
    """No force; records the Ray node that ran each of its episodes (a file per seed)."""

    name = "node-probe"

    def __init__(self, folder: str) -> None:
        super().__init__()
        self.folder = folder

    def attach(self, scenario, seed) -> None:
        (Path(self.folder) / f"{seed}.node").write_text(ray.get_runtime_context().get_node_id())


def with_cluster(work: Callable[[str], dict]) -> dict:
    """``work(address)`` against a fresh two-node cluster; adds the ids of its live nodes."""
    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 1, "include_dashboard": False})
    try:
        cluster.add_node(num_cpus=1)
        cluster.wait_for_nodes()
        result = work(cluster.address)
        ray.init(address=cluster.address)
        result["nodes"] = sorted(n["NodeID"] for n in ray.nodes() if n["Alive"])
        return result
    finally:
        if ray.is_initialized():
            ray.shutdown()
        cluster.shutdown()


def eval_grid(out: Path) -> dict:
    probes = out / "probes"
    probes.mkdir()

    def work(address: str) -> dict:
        results = ray_backend.run(**GRID, policy=[NodeProbe(str(probes)), "adaptive", "pd"], out=out / "grid",
                                  progress=False, address=address)  # fmt: skip
        (out / "cluster.json").write_text(json.dumps(results, default=str))
        return {"probe_nodes": sorted({p.read_text() for p in probes.glob("*.node")})}

    return with_cluster(work)


def rllib_run(out: Path) -> dict:
    def work(address: str) -> dict:
        # two EnvRunners of one CPU each on two one-CPU nodes: one runner per node, by resources
        assert train_main([*TRAIN, "--address", address, "--out", str(out / "train")]) == 0
        assert eval_main(["--backend", "ray", "--address", address, "--policy", f"rllib:{out / 'train'}",
                          "--episodes", "2", "--set", "duration=1.0", "--no-plots", "--quiet", "--trust-checkpoint",
                          "--out", str(out / "eval")]) == 0  # fmt: skip
        return {}

    return with_cluster(work)


if __name__ == "__main__":
    mode, folder = sys.argv[1], Path(sys.argv[2])
    print("RESULT " + json.dumps({"eval": eval_grid, "rllib": rllib_run}[mode](folder)), flush=True)
