"""tests/forkrun.py runs the suite's command lines forked from a server that has imported codesign: a
forked command line must be the spawned ``python -m codesign.cli`` one (output, exit code, folder,
environment, signals)."""
import os
import signal
import subprocess
import sys
import time

import forkrun
from conftest import REPO


def spawned(argv, cwd=REPO, env=None):
    return subprocess.run([sys.executable, "-m", "codesign.cli", *map(str, argv)], capture_output=True, text=True,
                          cwd=cwd, env=env, timeout=300)


def test_a_forked_command_line_says_and_exits_as_the_spawned_one(tmp_path):
    for argv in (["scenarios"], ["episode", "quick", "--set", "theta_spp=3", "--out", tmp_path / "e"], ["run"]):
        forked, real = forkrun.run(argv), spawned(argv)
        assert (forked.returncode, forked.stdout, forked.stderr) == (real.returncode, real.stdout, real.stderr), argv


def test_the_folder_and_environment_are_the_callers(tmp_path):
    env = dict(os.environ, TMPDIR=str(tmp_path))
    done = forkrun.run(["scenarios", "--copy", "quick", "mine"], cwd=tmp_path, env=env)
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "mine" / "quick.toml").read_text() == (REPO / "scenarios" / "quick.toml").read_text()


def test_a_killed_command_line_reports_the_signal(tmp_path):
    out, err = tmp_path / "out", tmp_path / "err"
    proc = forkrun.start(["adapt", "quick", "--live", "127.0.0.1:0", "--wait", "60"], out, err)
    deadline = time.monotonic() + 60
    while not (err.exists() and "listening on" in err.read_text()) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert proc.poll() is None
    proc.kill()
    assert proc.wait(30) == -signal.SIGKILL


def test_a_scripts_codesign_is_a_forked_command_line_with_the_scripts_own_streams(tmp_path):
    """forkrun.executable: `codesign` in a shell script, its output piped and its exit code tested."""
    (tmp_path / "bin").mkdir()
    script = 'codesign scenarios | head -1; codesign run; echo "exit $?"; codesign scenarios --copy quick mine'
    done = subprocess.run(["sh", "-c", script], capture_output=True, text=True, cwd=tmp_path, timeout=300,
                          env=forkrun.executable(tmp_path / "bin"))
    first, usage = spawned(["scenarios"]).stdout.splitlines()[0], spawned(["run"])
    assert done.stdout.splitlines()[:2] == [first, f"exit {usage.returncode}"] and usage.returncode != 0, done
    assert usage.stderr in done.stderr
    assert (tmp_path / "mine" / "quick.toml").is_file()
