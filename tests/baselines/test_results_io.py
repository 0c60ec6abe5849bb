"""Result folders of shoal-eval: checked, locked, published whole, names kept inside (issue 14)."""

from __future__ import annotations

import dataclasses
import json
import os
import stat
import subprocess
import sys
from pathlib import Path

import pytest

from shoal.baselines import evaluate, results_io
from shoal.baselines.evaluate import format_table, main, run
from shoal.baselines.results_io import (
    FolderLocked,
    OutputFolderError,
    ResultsNotWritten,
    output_folder,
    safe_name,
    verify_result_set,
)
from shoal.envs.fileio import atomic_write_text, clean_stale_temporaries

SHORT = {"duration": 1.0}


def _exit(argv):
    try:
        return main(argv)
    except SystemExit as exc:
        return exc.code


def test_second_process_on_one_folder_fails(tmp_path):
    out = tmp_path / "out"
    with output_folder(out, "test"):
        with pytest.raises(FolderLocked, match="in use by another process"):
            run("ismail2012", "zero", overrides=SHORT, out=out, plots=False, progress=False)
        proc = subprocess.run([sys.executable, "-m", "shoal.baselines.evaluate", "--policy", "zero", "--set",
                               "duration=1", "--no-plots", "--quiet", "--out", str(out)],
                              capture_output=True, text=True, timeout=120)  # fmt: skip
        detail = f"rc={proc.returncode} (negative: killed by a signal from outside the test), stderr={proc.stderr!r}"
        assert proc.returncode == 1 and "in use by another process" in proc.stderr, detail
        assert "Traceback" not in proc.stderr, detail
        assert not (out / "results.json").exists()
    run("ismail2012", "zero", overrides=SHORT, out=out, plots=False, progress=False)  # free again
    assert verify_result_set(out)


def test_failing_write_keeps_previous_set_and_the_episodes(tmp_path, monkeypatch, capsys):
    out = tmp_path / "out"
    run("ismail2012", "zero", overrides=SHORT, out=out, plots=False, progress=False)
    old = (out / "results.json").read_text()
    real = results_io.atomic_write_text
    calls = []

    def disk_full_on_second_file(path, text):
        calls.append(path)
        if len(calls) == 2:
            raise OSError(28, "No space left on device")
        return real(path, text)

    monkeypatch.setattr(results_io, "atomic_write_text", disk_full_on_second_file)
    with pytest.raises(ResultsNotWritten) as info:
        run("ismail2012", ["zero", "pd"], overrides=SHORT, out=out, plots=False, progress=False, overwrite=True)
    assert (out / "results.json").read_text() == old and verify_result_set(out)  # the old set, whole
    assert len(info.value.results["episodes"]) == 2
    saved = json.loads(info.value.saved_to.read_text())
    assert [e["policy"] for e in saved["episodes"]] == ["zero", "pd"]
    assert not [p for p in out.iterdir() if p.name.startswith(".publish-")]
    calls.clear()
    argv = ["--policy", "zero,pd", "--set", "duration=1", "--no-plots", "--quiet", "--out", str(out), "--overwrite"]
    rc = _exit(argv)
    err = capsys.readouterr().err
    assert rc == 1 and "No space left" in err and "computed episodes were saved to" in err and "Traceback" not in err
    info.value.saved_to.unlink()


def test_a_result_set_is_replaced_only_when_asked_and_then_whole(tmp_path, capsys, monkeypatch):
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    run("ismail2012", ["zero", "pd"], overrides=SHORT, out=out, progress=False)
    first = {p.name: p.read_bytes() for p in out.iterdir() if not p.name.startswith(".")}
    pd_figures = sorted(p.name for p in out.glob("ismail2012__pd__*.png"))
    assert len(pd_figures) == 3 and verify_result_set(out)
    sums = json.loads((out / "results.json").read_text())["sha256"]
    assert set(pd_figures) <= set(sums)  # the figures are in the manifest too
    # without --overwrite: refused before any episode, nothing touched
    assert _exit(["--policy", "zero", "--set", "duration=1", "--quiet", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "already holds a result set" in err and "--overwrite" in err and "[1/1]" not in err
    assert {p.name: p.read_bytes() for p in out.iterdir() if not p.name.startswith(".")} == first
    # interrupted while drawing the second pair's figures: the old set stays whole, figures included
    from shoal.baselines import systems

    real_plot = systems.plot_files
    calls = []

    def interrupted(rec, sc, pname, folder):
        calls.append(pname)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real_plot(rec, sc, pname, folder)

    monkeypatch.setitem(systems.SYSTEMS, "auv", dataclasses.replace(systems.SYSTEMS["auv"], plot=interrupted))
    with pytest.raises(KeyboardInterrupt):
        run("ismail2012", ["zero", "adaptive"], overrides=SHORT, out=out, progress=False, overwrite=True)
    assert {p.name: p.read_bytes() for p in out.iterdir() if not p.name.startswith(".")} == first
    assert not [p for p in out.iterdir() if p.name.startswith(".publish-")] and verify_result_set(out)
    monkeypatch.undo()
    # with --overwrite: the new set, and no figure of the old one's pd pair beside it
    run("ismail2012", ["zero", "adaptive"], overrides=SHORT, out=out, progress=False, overwrite=True)
    assert not list(out.glob("ismail2012__pd__*.png")) and len(list(out.glob("ismail2012__adaptive__*.png"))) == 3
    assert (out / "notes.txt").read_text() == "mine" and verify_result_set(out)
    listed = json.loads((out / "results.json").read_text())["files"]
    assert all(Path(f).parent == out and Path(f).is_file() for f in listed)


def test_manifest_detects_a_mixed_set(tmp_path):
    out = tmp_path / "out"
    run("ismail2012", "zero", overrides=SHORT, out=out, plots=False, progress=False)
    assert verify_result_set(out)
    (out / "episodes.csv").write_text("scenario,policy\nx,y\n")
    assert not verify_result_set(out)


def test_out_that_is_a_file_fails_before_simulating(tmp_path, capsys):
    target = tmp_path / "file"
    target.write_text("x")
    assert _exit(["--policy", "zero", "--out", str(target), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "is a file" in err and "[1/1]" not in err
    assert _exit(["--policy", "zero", "--out", "", "--quiet"]) == 2  # not silently the current folder
    assert "an empty name" in capsys.readouterr().err


def test_policy_names_never_leave_out(tmp_path):
    """A policy named with ../ components writes its plots inside out (safe file names)."""
    from shoal.baselines.rollout import ZeroController

    class Sneaky(ZeroController):
        name = "../../../../escaped/run0"

    out = tmp_path / "a" / "out"
    res = run("ismail2012", [Sneaky()], overrides=SHORT, out=out, progress=False)
    files = [os.path.realpath(f) for f in res["files"]]
    assert len(files) == 6 and all(f.startswith(os.path.realpath(out) + os.sep) for f in files)
    assert not (tmp_path / "escaped").exists()
    for name in ("../x", "..", ".hidden", "a/b", "ok-name"):
        safe = safe_name(name)
        assert "/" not in safe and not safe.startswith(".") and safe not in (".", "..")
    assert safe_name("ok-name") == "ok-name" and safe_name("a/b") != safe_name("a_b")


@pytest.mark.parametrize("mask", [0o022, 0o077, 0o002])
def test_file_modes_follow_the_umask(tmp_path, mask):
    old = os.umask(mask)
    try:
        path = atomic_write_text(tmp_path / "f.txt", "x")
    finally:
        os.umask(old)
    assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~mask


def test_stale_temporaries_are_cleaned_under_the_lock(tmp_path):
    out = tmp_path / "out"
    (out / "tasks").mkdir(parents=True)
    ours = [out / ".results.json.k2j4_9xa.shoal-tmp", out / "tasks" / ".a.json.abcdefgh.shoal-tmp"]
    # other tools' temporaries (also one of the mkstemp shape shoal used before), and another output
    # folder below this one, with a lock of its own and maybe a live writer: all left alone
    other_run = out / "sub"
    (other_run / ".publish-efgh5678").mkdir(parents=True)
    (other_run / ".shoal.lock").write_text("pid 1, shoal-eval")
    theirs = [out / ".notes.tmp", out / "data.tmp", out / ".results.json.tmp", out / ".notes.txt.ABCdef12.tmp",
              other_run / ".results.json.k2j4_9xa.shoal-tmp"]  # fmt: skip
    for p in ours + theirs:
        p.write_text("x")
    (out / ".publish-abcd1234").mkdir()
    with output_folder(out):
        pass
    assert not any(p.exists() for p in ours) and not (out / ".publish-abcd1234").exists()
    assert all(p.exists() for p in theirs) and (other_run / ".publish-efgh5678").is_dir()
    assert clean_stale_temporaries(tmp_path / "missing") == []
    path = atomic_write_text(out / "x.txt", "y")  # the names atomic_write uses are the ones cleaned
    assert path.read_text() == "y" and not list(out.glob("*.shoal-tmp"))


@pytest.mark.parametrize("planted", ["symlink", "fifo", "folder"])
def test_a_lock_file_that_is_not_a_regular_file_is_refused_untouched(tmp_path, planted):
    out, victim = tmp_path / "out", tmp_path / "victim.txt"
    out.mkdir()
    victim.write_text("DATA")
    lock = out / ".shoal.lock"
    {"symlink": lambda: lock.symlink_to(victim), "fifo": lambda: os.mkfifo(lock), "folder": lock.mkdir}[planted]()
    with pytest.raises(OutputFolderError, match="lock"), output_folder(out):
        pass
    assert victim.read_text() == "DATA"


@pytest.mark.parametrize(
    ("argv", "field"),
    [
        (["--set", "k_v=NaN"], "scenario.k_v"),
        (["--set", "sensor_noise=Infinity"], "scenario.sensor_noise"),
        (["--set", "initial_position_noise=NaN"], "scenario.initial_position_noise"),
        (["--set", "duration=true"], "scenario.duration"),
        (["--set", "duration=0.01"], "scenario.duration"),
        (["--set", "saturation=maybe"], "scenario.saturation"),
        (["--set", "name=../../x"], "--set name"),
        (["--seed", "-1"], "seed"),
        (["--episodes", "0"], "episodes"),
    ],
)
def test_bad_values_fail_before_any_work(tmp_path, capsys, argv, field):
    out = tmp_path / "out"
    assert _exit(["--policy", "zero,adaptive", "--quiet", "--out", str(out), *argv]) == 2
    err = capsys.readouterr().err
    assert field in err and "Traceback" not in err
    assert not out.exists()  # not even the folder was created


def test_ctrl_c_is_one_line(tmp_path, monkeypatch, capsys):
    def interrupted(**kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(evaluate, "run", interrupted)
    assert _exit(["--policy", "zero", "--out", str(tmp_path)]) == 130
    err = capsys.readouterr().err.strip()
    assert err.startswith("shoal-eval: interrupted") and len(err.splitlines()) == 1


def test_table_names_collision_steps_and_episodes_and_says_na():
    res = run("ismail2012", ["zero", "adaptive"], overrides=SHORT, progress=False)
    table = format_table(res)
    header = table.splitlines()[0]
    assert "coll_steps" in header and "coll_episodes" in header and "collisions " not in header
    zero_line = next(line for line in table.splitlines() if " zero " in line)
    assert "n/a" in zero_line and "nan" not in zero_line  # max_dV is undefined without a Lyapunov function


def test_unwritable_out_fails_before_simulating(tmp_path, monkeypatch, capsys):
    """A folder that cannot be written (read-only, full) fails at the start, not after the episodes."""

    def read_only(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(results_io.tempfile, "mkstemp", read_only)
    assert _exit(["--policy", "zero", "--out", str(tmp_path / "ro"), "--quiet", "--set", "duration=1"]) == 2
    err = capsys.readouterr().err
    assert "cannot write there (Permission denied)" in err and "Traceback" not in err


def test_file_size_limit_keeps_the_previous_set(tmp_path):
    """Under ``ulimit -f`` the new set is refused whole and the computed numbers are still printed."""
    import resource

    out = tmp_path / "out"
    run("ismail2012", "zero", overrides=SHORT, out=out, plots=False, progress=False)
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.name != ".shoal.lock"}
    limit = 4096  # bytes: the CSVs fit, results.json does not

    def small_files():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    proc = subprocess.run([sys.executable, "-m", "shoal.baselines.evaluate", "--policy", "zero,pd", "--set",
                           "duration=1", "--no-plots", "--quiet", "--out", str(out), "--overwrite"],
                          preexec_fn=small_files,
                          capture_output=True, text=True, timeout=120)  # fmt: skip
    assert proc.returncode == 1 and "File too large" in proc.stderr and "Traceback" not in proc.stderr
    assert " pd " in proc.stdout  # the table of the computed episodes
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.name != ".shoal.lock"} == before
    assert verify_result_set(out)
