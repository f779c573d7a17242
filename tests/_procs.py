"""Helpers for the reliability tests: commands from the checkout, an unprivileged user, process sessions.

Root ignores permission bits, so a test of an unwritable folder runs the
command as ``nobody``. The interpreter may live where ``nobody`` cannot read
(a root-only home), so the child keeps one capability, CAP_DAC_READ_SEARCH
(read and search anything), and gets no other: it cannot write where
``nobody`` may not. Without such a user (or where capabilities cannot be
kept) those tests are skipped, with the reason.
"""
from __future__ import annotations

import ctypes
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent


def env(**extra) -> dict:
    """The environment for a command run from the checkout."""
    e = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]))
    e.update(extra)
    return e


def command(argv: list[str]) -> list[str]:
    """``["scenario", ...]`` -> ``python -m rb_bullet.scenario ...``; ``["tools/x.py", ...]`` runs the script."""
    if argv[0].endswith(".py"):
        return [sys.executable, str(REPO / argv[0]), *argv[1:]]
    return [sys.executable, "-m", f"rb_bullet.{argv[0]}", *argv[1:]]


def one_line(p) -> str:
    """The single non-empty stderr line of a finished command (asserts there is exactly one, no traceback)."""
    out = (p.stdout or "") + (p.stderr or "")
    assert "Traceback" not in out, out
    lines = [ln for ln in (p.stderr or "").splitlines() if ln.strip()]
    assert len(lines) == 1, p.stderr
    return lines[0]


# -- an unprivileged user ------------------------------------------------------------------------------------

_CAP_DAC_READ_SEARCH = 2


def _drop_to(uid: int, gid: int) -> None:
    """In the child before exec: become uid/gid, keeping only CAP_DAC_READ_SEARCH (raised as ambient)."""
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.prctl(8, 1, 0, 0, 0) != 0:  # PR_SET_KEEPCAPS
        raise OSError(ctypes.get_errno(), "prctl(PR_SET_KEEPCAPS)")
    os.setgroups([])
    os.setgid(gid)
    os.setuid(uid)

    class Header(ctypes.Structure):
        _fields_ = [("version", ctypes.c_uint32), ("pid", ctypes.c_int)]

    class Data(ctypes.Structure):
        _fields_ = [("effective", ctypes.c_uint32), ("permitted", ctypes.c_uint32),
                    ("inheritable", ctypes.c_uint32)]

    bit = 1 << _CAP_DAC_READ_SEARCH
    data = (Data * 2)()
    data[0].effective = data[0].permitted = data[0].inheritable = bit
    if libc.capset(ctypes.byref(Header(0x20080522, 0)), data) != 0:  # _LINUX_CAPABILITY_VERSION_3
        raise OSError(ctypes.get_errno(), "capset")
    if libc.prctl(47, 2, _CAP_DAC_READ_SEARCH, 0, 0) != 0:  # PR_CAP_AMBIENT, PR_CAP_AMBIENT_RAISE
        raise OSError(ctypes.get_errno(), "prctl(PR_CAP_AMBIENT_RAISE)")


def _unprivileged():
    """(preexec_fn or None, reason to skip or None)."""
    if os.geteuid() != 0:
        return None, None  # permission bits already apply
    try:
        import pwd
        pw = pwd.getpwnam("nobody")
    except (ImportError, KeyError):
        return None, "no user 'nobody' to run as"

    def preexec():
        _drop_to(pw.pw_uid, pw.pw_gid)

    try:
        p = subprocess.run([sys.executable, "-c", "import os, numpy; print(os.geteuid())"], preexec_fn=preexec,
                           capture_output=True, text=True, timeout=60)
    except (OSError, subprocess.SubprocessError) as e:
        return None, f"cannot run as 'nobody' keeping CAP_DAC_READ_SEARCH: {e}"
    if p.returncode != 0 or p.stdout.strip() != str(pw.pw_uid):
        return None, f"cannot run Python as 'nobody': {p.stderr.strip()[-200:]}"
    return preexec, None


_CACHED: list = []


def unprivileged():
    """A ``preexec_fn`` that runs a command as an unprivileged user (None when already one); skips if none."""
    if not _CACHED:
        _CACHED.append(_unprivileged())
    preexec, why = _CACHED[0]
    if why is not None:
        pytest.skip(why)
    return preexec


def read_only_dir(path: Path) -> Path:
    """A folder nobody but root may write (0555): a root-owned folder an unprivileged user cannot write."""
    path.mkdir(parents=True, exist_ok=True)
    path.chmod(0o555)
    return path


def open_dir(path: Path) -> Path:
    """A folder anybody may write (0777), for the outputs of an unprivileged command."""
    path.mkdir(parents=True, exist_ok=True)
    path.chmod(0o777)
    return path


# -- processes -----------------------------------------------------------------------------------------------

def session(sid: int) -> list[tuple[int, str]]:
    """The live processes (pid, command line) of session ``sid`` (zombies excluded)."""
    found = []
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            stat = Path(f"/proc/{d}/stat").read_text()
            cmd = Path(f"/proc/{d}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        fields = stat[stat.rindex(")") + 2:].split()
        if fields[0] != "Z" and int(fields[3]) == sid:
            found.append((int(d), cmd.strip()))
    return found


def wait_for(cond, timeout: float, step: float = 0.05):
    """Poll ``cond()`` until it is truthy (its value) or ``timeout`` seconds pass (the last value)."""
    t0 = time.monotonic()
    v = cond()
    while not v and time.monotonic() - t0 < timeout:
        time.sleep(step)
        v = cond()
    return v


def maps(pid: int) -> str:
    """``/proc/PID/maps`` (the files a process has mapped), empty when it is gone."""
    try:
        return Path(f"/proc/{pid}/maps").read_text()
    except OSError:
        return ""
