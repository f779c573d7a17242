"""Reliability of ``tools/sweep.py`` (issue 20): no orphaned worker, no traceback, no lost record or history entry.

Through the real command: a sweep started in its own session is signalled,
and the test looks for any process of that session left behind.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from _procs import command, env, one_line, session, wait_for

T = 180
GRID = ["--scenario", "tower", "--F", "5,10,25", "--seeds", "3", "--robots", "20", "--workers", "2", "--quiet"]


def _start_sweep(out: Path, settle: float = 1.0) -> subprocess.Popen:
    """The issue's sweep, in its own session, ``settle`` seconds after both its workers were started."""
    p = subprocess.Popen(command(["tools/sweep.py", *GRID, "--out", str(out)]), env=env(), cwd=out.parent,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    workers = lambda: [c for _, c in session(p.pid) if "spawn_main" in c]  # noqa: E731
    assert wait_for(lambda: len(workers()) >= 2 or p.poll() is not None, 120), p.communicate()
    time.sleep(settle)  # 0: the workers are still importing; 1 s: they are into their first runs
    assert p.poll() is None, "the sweep ended before the test could signal it"
    return p


def _left_behind(p: subprocess.Popen, within: float = 5.0) -> list:
    p.wait(timeout=T)
    return wait_for(lambda: not session(p.pid), within) or session(p.pid)


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL], ids=["SIGTERM", "SIGKILL"])
def test_no_worker_outlives_a_killed_driver(tmp_path, sig):
    """Case 1: SIGTERM or SIGKILL to the driver: within a few seconds no worker (nor the resource tracker) lives."""
    p = _start_sweep(tmp_path / "s")
    try:
        os.kill(p.pid, sig)
        left = _left_behind(p)
        assert left is True, f"left behind: {left}"
        if sig == signal.SIGTERM:
            assert p.returncode == 143
            err = p.stderr.read()
            assert "Traceback" not in err and err.strip().startswith("interrupted"), err
    finally:
        for pid, _ in session(p.pid):
            os.kill(pid, signal.SIGKILL)


@pytest.mark.parametrize("settle", [0.0, 0.3, 1.5], ids=["starting", "importing", "running"])
def test_ctrl_c_to_the_group_is_one_line(tmp_path, settle):
    """Case 12: Ctrl-C to the whole process group of a --workers 2 sweep: one line, exit 130, nothing left."""
    p = _start_sweep(tmp_path / "s", settle)
    try:
        os.killpg(p.pid, signal.SIGINT)
        _, err = p.communicate(timeout=T)
        assert p.returncode == 130, err
        assert "Traceback" not in err, err
        assert err.strip().splitlines() == ["interrupted: finished runs are recorded; rerun the command to resume"]
        left = wait_for(lambda: not session(p.pid), 5.0) or session(p.pid)
        assert left is True, f"left behind: {left}"
    finally:
        for pid, _ in session(p.pid):
            os.kill(pid, signal.SIGKILL)


def _sweep(out: Path, *extra, seeds: str = "2"):
    return subprocess.run(command(["tools/sweep.py", "--scenario", "tower", "--F", "10", "--seeds", seeds,
                                   "--robots", "2", "--out", str(out), *extra]),
                          env=env(), cwd=out.parent, capture_output=True, text=True, timeout=T)


@pytest.mark.parametrize("damage", ["records_file", "history_folder", "history_garbage"])
def test_damaged_sweep_folder_is_one_line(tmp_path, damage):
    """Case 10: records/ a file, sweep.json a folder or not JSON: one line, exit 2, nothing added."""
    out = tmp_path / "s"
    out.mkdir()
    if damage == "records_file":
        (out / "records").write_text("not a folder\n")
    elif damage == "history_folder":
        (out / "sweep.json").mkdir()
    else:
        (out / "sweep.json").write_text("{half a history")
    before = sorted(p.name for p in out.iterdir())
    p = _sweep(out)
    assert p.returncode == 2
    line = one_line(p)
    assert ("records" if damage == "records_file" else "sweep.json") in line
    assert sorted(p.name for p in out.iterdir()) == before, "the damaged folder was changed"


@pytest.mark.parametrize("retry", [False, True], ids=["plain", "retry-errors"])
def test_corrupt_record_is_rerun(tmp_path, retry):
    """Case 11: a truncated record is not done: the rerun says so, runs it again and writes it whole."""
    out = tmp_path / "s"
    p = _sweep(out)
    assert p.returncode == 0, p.stderr
    recs = sorted((out / "records").glob("*.json"))
    assert len(recs) == 2
    whole = json.loads(recs[0].read_text())
    recs[0].write_text(recs[0].read_text()[:40])  # cut short
    p = _sweep(out, *(["--retry-errors"] if retry else []))
    assert p.returncode == 0, p.stderr
    assert "Traceback" not in p.stderr
    assert f"1 record(s) in {out / 'records'} did not parse and are run again: {recs[0].name}" in p.stderr
    assert "1 ran" in p.stdout and "1 already done" in p.stdout, p.stdout
    again = json.loads(recs[0].read_text())
    timings = ("wall_s", "cpu_s")
    assert {k: v for k, v in again.items() if k not in timings} == {k: v for k, v in whole.items() if k not in timings}


def test_two_sweeps_on_one_folder_keep_every_history_entry(tmp_path):
    """Two sweeps at once on one folder lost a history entry; eight processes adding 10 entries each lose none."""
    out = tmp_path / "s"
    out.mkdir()
    code = ("import time; from rb_bullet import sweeps\n"
            "from pathlib import Path\n"
            "time.sleep(max(0.0, {t0!r} - time.time()))\n"
            "for i in range(10):\n"
            "    sweeps._note(Path({path!r}), {{'argv': [str(i)], 'pid': __import__('os').getpid()}})\n")
    t0 = time.time() + 3.0  # all start together
    src = code.format(t0=t0, path=str(out / "sweep.json"))
    procs = [subprocess.Popen([sys.executable, "-c", src], env=env(), stderr=subprocess.PIPE, text=True)
             for _ in range(8)]
    for q in procs:
        _, err = q.communicate(timeout=T)
        assert q.returncode == 0, err
    history = json.loads((out / "sweep.json").read_text())["history"]
    assert len(history) == 80


def test_sweep_commands_on_one_folder_both_recorded(tmp_path):
    """Two sweep commands started together on one folder: both history entries, every record."""
    out = tmp_path / "s"
    procs = [subprocess.Popen(command(["tools/sweep.py", "--scenario", "tower", "--F", f, "--seeds", "1",
                                       "--robots", "1", "--out", str(out), "--quiet"]),
                              env=env(), cwd=tmp_path, stderr=subprocess.PIPE, text=True) for f in ("5", "10")]
    for q in procs:
        _, err = q.communicate(timeout=T)
        assert q.returncode == 0, err
    assert len(json.loads((out / "sweep.json").read_text())["history"]) == 2
    assert len(list((out / "records").glob("*.json"))) == 2
