"""Nothing lost: a run stopped by a signal leaves complete files for the robots finished, or none; never half.

SIGINT (Ctrl-C) and SIGTERM stop the run after the current flip and write the
robots finished so far, marked ``"interrupted": true``; SIGKILL cannot be
caught, so there the atomic writes (temporary file, rename, the summary last)
are what keeps every final name complete.

The runs are the real command (``rb_bullet.scenario.main``) in a child
process, started through a small driver that adds what a test needs and the
command lacks: a line on stdout after each robot joins (so the signal is sent
once robots are finished, however loaded the machine), or a SIGKILL of
itself at a chosen point inside ``output.write``.
"""
from __future__ import annotations

import csv
import io
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from rb_bullet.core import output
from rb_bullet.core.config import get
from rb_bullet.sim import build

REPO = Path(__file__).resolve().parent.parent
FINAL = ("summary.json", "growth.csv", "structure.json")
SEED = 0

# after each joined robot: "joined <n>" on stdout (the command's own hooks run after it)
_PROGRESS = """
from rb_bullet.sim import build
_run = build.run
def run(sc, **kw):
    inner = kw.get("on_robot")

    def on_robot(res, world):
        print("joined", len(res.rows), flush=True)
        if inner is not None:
            inner(res, world)
    kw["on_robot"] = on_robot
    return _run(sc, **kw)
build.run = run
"""
# SIGKILL of the process itself inside the atomic write of KILL_AT, its data written, not yet renamed
_KILL_IN_WRITE = """
import os, signal
_replace = os.replace
def replace(src, dst, *a, **k):
    if os.path.basename(str(dst)) == KILL_AT:
        os.kill(os.getpid(), signal.SIGKILL)
    return _replace(src, dst, *a, **k)
os.replace = replace
"""


def _start(out: Path, robots: int, setup: str) -> subprocess.Popen:
    code = (f"{setup}\nimport sys\nfrom rb_bullet.scenario import main\n"
            f"sys.exit(main(['tower', '--robots', '{robots}', '--seed', '{SEED}', '--out', {str(out)!r}, '--quiet']))")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]))
    return subprocess.Popen([sys.executable, "-c", code], cwd=out.parent, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _signal_after(out: Path, sig: int, joined: int) -> tuple[int, str, int]:
    """Start a 100-robot tower, send ``sig`` once ``joined`` robots have joined; (exit status, stderr, joined)."""
    p = _start(out, 100, _PROGRESS)
    seen = 0
    t0 = time.monotonic()
    while seen < joined:
        line = p.stdout.readline()
        assert line, f"the run ended after {seen} robots, before the signal: {p.communicate()[1]}"
        seen = int(line.split()[1])
        assert time.monotonic() - t0 < 300, "no progress"
    p.send_signal(sig)
    _, err = p.communicate(timeout=120)
    return p.returncode, err, seen


def _read(out: Path) -> tuple[dict, list[dict], dict]:
    s = json.loads((out / "summary.json").read_text())
    rows = list(csv.DictReader(io.StringIO((out / "growth.csv").read_text())))
    st = json.loads((out / "structure.json").read_text())
    return s, rows, st


def _reference(robots: int):
    """The first ``robots`` robots of the same seed, run to completion in this process, as written."""
    res = build.run(get("tower").with_overrides(robots=robots, seed=SEED))
    rows = list(csv.DictReader(io.StringIO(output.growth_csv(res))))
    return res.summary(), rows, json.loads(json.dumps(output.structure_json(res)))


def _no_wall(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)], ids=["SIGINT", "SIGTERM"])
def test_signal_writes_the_robots_finished(tmp_path, sig, code):
    out = tmp_path / "run"
    rc, err, seen = _signal_after(out, sig, joined=2)
    assert "Traceback" not in err, err
    assert rc == code, err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("interrupted: wrote the"), err
    assert not [p.name for p in out.iterdir() if p.name.endswith(".tmp")], "temporary file left behind"
    assert sorted(p.name for p in out.iterdir()) == sorted(FINAL)
    s, rows, st = _read(out)
    n = s["robots"]
    assert n >= seen >= 2, f"{n} robots written, {seen} had joined before the signal"
    assert s["interrupted"] is True and f"the {n} robots" in lines[0]
    assert len(rows) == n == s["joined"] == len(st["robots"]) == sum(s["stop_reasons"].values())
    # exactly what an uninterrupted run of the same seed has after n robots
    ref_s, ref_rows, ref_st = _reference(n)
    assert _no_wall(rows) == _no_wall(ref_rows)
    assert st == ref_st
    # (what `end` says of an interrupted run is for the run itself to say; the rest is the same)
    def strip(d):
        return {k: v for k, v in d.items() if k not in ("wall_s", "interrupted", "end")}

    assert strip(s) == strip(ref_s)


@pytest.mark.parametrize("kill_at", ["growth.csv", "structure.json", "summary.json"])
def test_sigkill_inside_the_write_leaves_no_summary(tmp_path, kill_at):
    """Killed while writing the results (a file's data written, not yet renamed): no summary.json.

    Every file that is there under its final name is whole.
    """
    out = tmp_path / "run"
    p = _start(out, 3, f"KILL_AT = {kill_at!r}\n{_KILL_IN_WRITE}")
    _, err = p.communicate(timeout=300)
    assert p.returncode == -signal.SIGKILL, f"the kill inside the write of {kill_at} never came: {err}"
    assert not (out / "summary.json").exists(), "a summary.json beside a run that was not written out"
    order = ["growth.csv", "structure.json", "summary.json"]
    done = order[:order.index(kill_at)]
    assert sorted(f for f in FINAL if (out / f).exists()) == sorted(done)
    ref_s, ref_rows, ref_st = _reference(3)
    if "growth.csv" in done:
        rows = list(csv.DictReader(io.StringIO((out / "growth.csv").read_text())))
        assert _no_wall(rows) == _no_wall(ref_rows)
    if "structure.json" in done:
        assert json.loads((out / "structure.json").read_text()) == ref_st


def test_a_write_cut_short_leaves_no_stale_summary(tmp_path, monkeypatch):
    """Rewriting a folder that holds an older run: cut off before the summary, the old summary is gone."""
    sc = get("tower").with_overrides(robots=2)
    res = build.run(sc)
    output.write(res, tmp_path)
    s, rows, _ = _read(tmp_path)
    assert s["robots"] == len(rows) == 2

    real = os.replace

    def killed_at_structure(src, dst):
        if str(dst).endswith("structure.json"):
            raise KeyboardInterrupt
        return real(src, dst)

    monkeypatch.setattr(os, "replace", killed_at_structure)
    res.rows = res.rows[:1]  # a different run's growth
    with pytest.raises(KeyboardInterrupt):
        output.write(res, tmp_path)
    assert not (tmp_path / "summary.json").exists()
    assert not [p.name for p in tmp_path.iterdir() if p.name.endswith(".tmp")]
    assert len(list(csv.DictReader(io.StringIO((tmp_path / "growth.csv").read_text())))) == 1
