"""Nothing lost: a run stopped by a signal leaves no result files or complete ones, never half a file.

SIGINT (Ctrl-C) and SIGTERM stop the run after the current flip and write the
robots finished so far, marked ``"interrupted": true``; SIGKILL cannot be
caught, so there the atomic writes (temporary file, rename, the summary last)
are what keeps every final name complete.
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


def _start(out: Path) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]))
    return subprocess.Popen([sys.executable, "-m", "rb_bullet.scenario", "tower", "--robots", "100",
                             "--out", str(out), "--quiet"], cwd=out.parent, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _signal_mid_run(out: Path, sig: int) -> tuple[int, str]:
    """Start a 100-robot tower (about 8 s), send ``sig`` about 2 s in (once its folder exists), wait for it."""
    p = _start(out)
    t0 = time.monotonic()
    while not out.exists() and p.poll() is None and time.monotonic() - t0 < 60:
        time.sleep(0.05)
    time.sleep(max(0.0, 2.0 - (time.monotonic() - t0)) + 0.5)
    assert p.poll() is None, "the run ended before the signal: it must still be running"
    p.send_signal(sig)
    _, err = p.communicate(timeout=120)
    return p.returncode, err


def _check_complete(out: Path, interrupted: bool | None = None) -> int:
    """The final files in ``out`` are complete and agree; returns the robots written (0: none)."""
    present = [f for f in FINAL if (out / f).exists()]
    if "summary.json" not in present:
        # no summary: the run wrote nothing it calls complete; what is there must still be whole
        if (out / "growth.csv").exists():
            rows = list(csv.DictReader(io.StringIO((out / "growth.csv").read_text())))
            assert all(r["wall_s"] not in (None, "") for r in rows), "growth.csv is half-written"
        if (out / "structure.json").exists():
            json.loads((out / "structure.json").read_text())
        return 0
    assert set(present) == set(FINAL), f"summary.json without {set(FINAL) - set(present)}"
    s = json.loads((out / "summary.json").read_text())
    rows = list(csv.DictReader(io.StringIO((out / "growth.csv").read_text())))
    st = json.loads((out / "structure.json").read_text())
    assert len(rows) == s["robots"] == sum(s["stop_reasons"].values())
    assert len(st["robots"]) == s["joined"]
    assert [int(r["n"]) for r in rows] == list(range(1, s["robots"] + 1))
    if interrupted is not None:
        assert s["interrupted"] is interrupted
    return s["robots"]


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)], ids=["SIGINT", "SIGTERM"])
def test_signal_writes_finished_robots_or_nothing(tmp_path, sig, code):
    out = tmp_path / "run"
    rc, err = _signal_mid_run(out, sig)
    assert "Traceback" not in err, err
    assert rc == code, err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("interrupted"), err
    assert not [p.name for p in out.iterdir() if p.name.endswith(".tmp")], "temporary file left behind"
    n = _check_complete(out, interrupted=True)
    assert (n > 0) == ("wrote the" in lines[0])


def test_sigkill_leaves_no_half_file(tmp_path):
    out = tmp_path / "run"
    rc, err = _signal_mid_run(out, signal.SIGKILL)
    assert rc == -signal.SIGKILL
    assert "Traceback" not in err
    # leftover *.tmp files are allowed after SIGKILL; the final names must be whole
    _check_complete(out)


def test_a_write_cut_short_leaves_no_stale_summary(tmp_path, monkeypatch):
    """Rewriting a folder that holds an older run: cut off before the summary, the old summary is gone."""
    sc = get("tower").with_overrides(robots=2)
    res = build.run(sc)
    output.write(res, tmp_path)
    assert _check_complete(tmp_path) == 2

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
    assert _check_complete(tmp_path) == 0
