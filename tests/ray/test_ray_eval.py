"""``shoal-eval --backend ray``: the same numbers and files as the local backend, per-task
results kept across failures, reruns that skip finished tasks."""

from __future__ import annotations

import json
import sys

import pytest

from shoal.baselines import ray_backend
from shoal.baselines.evaluate import main, run
from shoal.baselines.rollout import ZeroController

pytestmark = pytest.mark.ray

SHORT = {"duration": 2.0}


class Flaky(ZeroController):
    """No force; raises in the episodes whose seed is in ``fail_seeds``."""

    name = "flaky"

    def __init__(self, fail_seeds=()) -> None:
        super().__init__()
        self.fail_seeds = tuple(fail_seeds)
        self._seed = None

    def attach(self, scenario, seed) -> None:
        self._seed = seed

    def compute(self, state, reference, t):
        if self._seed in self.fail_seeds:
            raise RuntimeError(f"injected failure at seed {self._seed}")
        return super().compute(state, reference, t)


@pytest.fixture(autouse=True)
def _pickle_this_module_by_value(ray_local):
    # Ray workers cannot import this test module: ship Flaky by value.
    import ray.cloudpickle

    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])
    yield
    ray.cloudpickle.unregister_pickle_by_value(sys.modules[__name__])


def _without_volatile(results):
    res = json.loads(json.dumps(results, default=str))
    for ep in res["episodes"]:
        ep.pop("wall_s")
    res.pop("sha256", None)  # episodes.csv holds the wall-clock times
    res["config"].pop("created")
    res["config"].pop("out")
    res["files"] = [f.rsplit("/", 1)[-1] for f in res["files"]]
    return res


def test_ray_grid_matches_local(tmp_path):
    grid = dict(scenario="ismail2012", policy=["adaptive", "pd"], episodes=2, seed=3, overrides=SHORT)
    local = run(**grid, out=tmp_path / "local", progress=False)
    remote, stats = ray_backend.run_grid(**grid, out=tmp_path / "ray", progress=False)
    assert len(stats["executed"]) == stats["tasks"] == 4 and not stats["skipped"]
    assert _without_volatile(remote) == _without_volatile(local)
    on_disk = {side: json.loads((tmp_path / side / "results.json").read_text()) for side in ("local", "ray")}
    assert _without_volatile(on_disk["ray"]) == _without_volatile(on_disk["local"])
    for name in ("results.csv", "episodes.csv"):
        assert (tmp_path / "ray" / name).is_file()
    assert (tmp_path / "ray" / "results.csv").read_text() == (tmp_path / "local" / "results.csv").read_text()
    assert sorted(p.name for p in (tmp_path / "ray").glob("*.png")) == sorted(
        p.name for p in (tmp_path / "local").glob("*.png")
    )
    tasks = sorted(p.name for p in (tmp_path / "ray" / "tasks").glob("*.json"))
    assert (tmp_path / "ray" / "tasks" / "figures").is_dir()  # the figures stay with their tasks, copied into OUT
    assert tasks == sorted(f"ismail2012__{p}__{s}.json" for p in ("adaptive", "pd") for s in (3, 4))


def test_rerun_skips_finished_tasks(tmp_path):
    grid = dict(scenario="ismail2012", policy=["adaptive", "zero"], episodes=2, overrides=SHORT, plots=False)
    first, stats = ray_backend.run_grid(**grid, out=tmp_path, progress=False)
    assert len(stats["executed"]) == 4
    (tmp_path / "tasks" / "ismail2012__zero__1.json").unlink()
    again, stats = ray_backend.run_grid(**grid, out=tmp_path, progress=False, overwrite=True)
    assert stats["executed"] == ["ismail2012__zero__1.json"] and len(stats["skipped"]) == 3
    assert _without_volatile(again)["rows"] == _without_volatile(first)["rows"]
    # Another scenario override makes every stored task stale: all recomputed.
    _, stats = ray_backend.run_grid(**dict(grid, overrides={"duration": 1.0}), out=tmp_path, progress=False,
                                    overwrite=True)  # fmt: skip
    assert len(stats["executed"]) == 4 and not stats["skipped"]


def test_failed_task_keeps_finished_results(tmp_path):
    grid = dict(scenario="ismail2012", episodes=2, overrides=SHORT, plots=False, progress=False)
    with pytest.raises(ray_backend.GridError, match=r"1 of 4 tasks failed.*ismail2012__flaky__1.json"):
        ray_backend.run_grid(policy=["adaptive", Flaky(fail_seeds=[1])], out=tmp_path, **grid)
    kept = sorted(p.name for p in (tmp_path / "tasks").iterdir())
    assert kept == ["ismail2012__adaptive__0.json", "ismail2012__adaptive__1.json", "ismail2012__flaky__0.json"]
    assert not (tmp_path / "results.json").exists()
    res, stats = ray_backend.run_grid(policy=["adaptive", Flaky()], out=tmp_path, **grid)
    assert stats["executed"] == ["ismail2012__flaky__1.json"] and len(stats["skipped"]) == 3
    assert [r["n_episodes"] for r in res["rows"]] == [2, 2]
    assert (tmp_path / "results.json").is_file()


def test_cli_ray_backend(tmp_path, capsys):
    out = tmp_path / "cli"
    rc = main(["--backend", "ray", "--policy", "adaptive,zero", "--set", "duration=1", "--no-plots",
               "--out", str(out), "--quiet"])  # fmt: skip
    assert rc == 0
    assert "adaptive" in capsys.readouterr().out
    assert len(json.loads((out / "results.json").read_text())["episodes"]) == 2
    assert len(list((out / "tasks").glob("*.json"))) == 2


def test_ray_session_validates_arguments():
    with pytest.raises(ValueError, match="local Ray only"), ray_backend.ray_session("auto", 2):
        pass
    with pytest.raises(ValueError, match="positive integer"), ray_backend.ray_session(None, 0):
        pass


def test_task_cache_follows_the_policy_files(tmp_path):
    """A retrained sb3: folder invalidates its cached task files (the key holds their SHA-256)."""
    import yaml
    from stable_baselines3 import PPO

    from shoal.baselines.sb3_files import save_vecnormalize
    from shoal.train.config import apply_overrides, load_config
    from shoal.train.residual import zero_init_policy_output
    from shoal.train.sb3_trainer import make_vec_env

    folder = tmp_path / "policy"
    folder.mkdir()
    cfg = apply_overrides(load_config("ppo_union-boundary-residual"), ["scenario=ismail2012", "n_envs=1"])
    venv = make_vec_env(cfg, 1, seed=0)
    model = PPO("MlpPolicy", venv, n_steps=64, batch_size=64)
    zero_init_policy_output(model)
    model.save(folder / "final_model.zip")
    save_vecnormalize(venv, folder / "final_vecnormalize.npz")
    (folder / "config.yaml").write_text(yaml.safe_dump(cfg))
    grid = dict(scenario="ismail2012", policy=[f"sb3:{folder}", "zero"], episodes=1, overrides=SHORT, plots=False)
    _, stats = ray_backend.run_grid(**grid, out=tmp_path / "out", progress=False)
    assert len(stats["executed"]) == 2
    with pytest.raises(ValueError, match="already holds a result set"):  # a finished set is not replaced unasked
        ray_backend.run_grid(**grid, out=tmp_path / "out", progress=False)
    _, stats = ray_backend.run_grid(**grid, out=tmp_path / "out", progress=False, overwrite=True)
    assert not stats["executed"] and len(stats["skipped"]) == 2
    venv.obs_rms.mean += 1.0  # "retrained": other statistics, same names
    save_vecnormalize(venv, folder / "final_vecnormalize.npz")
    _, stats = ray_backend.run_grid(**grid, out=tmp_path / "out", progress=False, overwrite=True)
    assert len(stats["executed"]) == 1 and stats["executed"][0].startswith("ismail2012__sb3_")


def test_sigterm_shuts_the_drivers_ray_down(tmp_path):
    """Killing a driver (SIGTERM) inside ray_session leaves no Ray process behind."""
    import os
    import signal
    import subprocess
    import time

    script = (
        "import os, time, ray\n"
        "from shoal.baselines.ray_backend import ray_session\n"
        "def worker_pid():\n"
        "    return os.getpid()\n"
        "with ray_session(num_cpus=1):\n"
        "    node = ray._private.worker._global_node\n"
        "    pids = [p.process.pid for infos in node.all_processes.values() for p in infos]\n"
        "    pids.append(ray.get(ray.remote(worker_pid).remote()))\n"
        "    print(' '.join(map(str, pids)), flush=True)\n"
        "    time.sleep(300)\n"
    )
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                            text=True)  # fmt: skip
    try:
        pids = [int(p) for p in proc.stdout.readline().split()]
        assert pids, "the driver reported no Ray processes"
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=120) != 0
    finally:
        if proc.poll() is None:
            proc.kill()

    def alive(pid):
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return False
        try:  # a zombie waiting for init to reap it is not running
            return open(f"/proc/{pid}/stat").read().split()[2] != "Z"
        except OSError:
            return False

    deadline = time.time() + 60
    while time.time() < deadline and any(alive(p) for p in pids):
        time.sleep(0.5)
    assert not [p for p in pids if alive(p)]


def test_batched_ray_grid_matches_local_and_resumes_with_any_batch(tmp_path):
    grid = dict(scenario="ismail2012", policy=["adaptive", "pd"], episodes=3, seed=5,
                overrides={"duration": 1.0, "initial_position_noise": 0.05}, plots=False)  # fmt: skip
    local = run(**grid, progress=False)
    remote, stats = ray_backend.run_grid(**grid, out=tmp_path, progress=False, batch=2)
    assert len(stats["executed"]) == stats["tasks"] == 6  # one file per episode, 4 Ray tasks
    strip = lambda res: [{k: v for k, v in e.items() if k != "wall_s"} for e in res["episodes"]]  # noqa: E731
    assert json.dumps(strip(remote)) == json.dumps(strip(local))
    (tmp_path / "tasks" / "ismail2012__pd__6.json").unlink()
    again, stats = ray_backend.run_grid(**grid, out=tmp_path, progress=False, batch=3, overwrite=True)
    assert stats["executed"] == ["ismail2012__pd__6.json"] and len(stats["skipped"]) == 5
    assert json.dumps(strip(again)) == json.dumps(strip(local))


def test_task_keys_hold_the_uvms_policy_files_and_the_code(tmp_path):
    """A UVMS sb3: folder is part of its tasks' key as a multi-AUV one is, and so is shoal's source:
    a task file written under another policy file or another code is stale."""
    import shutil

    from shoal.baselines.results_io import code_fingerprint
    from shoal.baselines.systems import SYSTEMS
    from shoal.baselines.uvms_policy import UVMS_SHIPPED, resolve_trained_policy
    from shoal.envs.tasks.scenarios import uvms_scenario

    uvms = SYSTEMS["uvms"]
    shipped = next(iter(UVMS_SHIPPED))
    folder = tmp_path / "uvms_policy"
    shutil.copytree(resolve_trained_policy(shipped), folder)
    name = f"sb3:{folder}"
    before = uvms.fingerprint(name)
    assert before == uvms.fingerprint(shipped) and len(before) == 64
    assert uvms.fingerprint("uvms-adaptive") is None
    stats = next(folder.glob("*vecnormalize*"))
    stats.write_bytes(stats.read_bytes() + b"\0")  # "retrained": other bytes, same names
    assert uvms.fingerprint(name) != before

    sc = uvms_scenario("uvms-sim1", duration=0.1)
    task = ray_backend.Task(sc, name, 0, 7, False, uvms.fingerprint(name), system="uvms")
    assert task.key()["code_sha256"] == code_fingerprint() and len(code_fingerprint()) == 64
    path = tmp_path / task.filename
    ray_backend.write_task(path, task, {"seed": 7}, [])
    assert ray_backend.read_task(path, task) == ({"seed": 7}, [])
    stored = json.loads(path.read_text())
    stored["key"]["code_sha256"] = "0" * 64  # written by another version of the code
    path.write_text(json.dumps(stored))
    assert ray_backend.read_task(path, task) is None
    other = ray_backend.Task(sc, name, 0, 7, False, before, system="uvms")  # the policy before retraining
    ray_backend.write_task(path, other, {"seed": 7}, [])
    assert ray_backend.read_task(path, task) is None


def test_a_tasks_file_in_out_is_a_one_line_error(tmp_path, capsys):
    (tmp_path / "tasks").write_text("mine")
    with pytest.raises(SystemExit) as exc:
        main(["--backend", "ray", "--policy", "zero", "--set", "duration=1", "--no-plots", "--quiet",
              "--out", str(tmp_path)])  # fmt: skip
    assert exc.value.code == 2 and "tasks is a file" in capsys.readouterr().err
    assert (tmp_path / "tasks").read_text() == "mine"
