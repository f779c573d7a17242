"""The command ``python -m rb_bullet.gait``: walk one robot in a test world and print its flips.

    python -m rb_bullet.gait --world wall --flips 20 [--seed S] [--snapshots DIR] [--video walk.mp4]

The gait itself is ``sim.climber``; the test worlds are ``experiments.worlds``.
Bad input gets one line on stderr and exit status 2 (the output paths and the
display for ``--gui`` are checked before the walk). The trace prints only
what was measured: peak torque, pivot drift and penetration need
``--monitor`` (per-step checks) and read ``n/a`` without it. A snapshot or
video that cannot be written is one line and exit status 1, after the trace.
"""
from __future__ import annotations

if __name__ == "__main__":  # Ctrl-C during the imports below: one line, no traceback
    from .startup import one_blas_thread, quiet_start_up
    quiet_start_up()
    one_blas_thread()   # before numpy loads: the truss's vectors are too small for BLAS threads

import dataclasses  # noqa: E402
import os  # noqa: E402
import socket  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

from .startup import interruptible, run_main  # noqa: E402

#: The trace's fields that only ``--monitor`` measures (None without it).
MONITORED = ("peak_torque", "drift", "penetration")


def measured(trace, monitor: bool) -> list:
    """The per-flip traces with what was not measured set to None (``MONITORED`` without ``monitor``)."""
    if monitor:
        return list(trace)
    return [dataclasses.replace(tr, **{k: None for k in MONITORED}) for tr in trace]


def display_problem(env=os.environ) -> str | None:
    """Why Bullet's GUI cannot open here (None when a display looks reachable).

    Bullet's GUI ends the process with status 1 and no message when it finds
    no X server, so the display is looked for first: ``DISPLAY`` set, and its
    server's socket (local) or port (remote) answering.
    """
    if sys.platform in ("darwin", "win32"):
        return None
    disp = env.get("DISPLAY", "")
    if not disp:
        return "--gui needs a display, and DISPLAY is not set"
    host, _, rest = disp.rpartition(":")
    try:
        num = int(rest.split(".")[0])
    except ValueError:
        return f"--gui: DISPLAY={disp!r} is not a display name (such as :0)"
    try:
        if host in ("", "unix") or host.startswith("/"):
            path = host if host.startswith("/") else f"/tmp/.X11-unix/X{num}"
            with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
                s.settimeout(2.0)
                try:
                    s.connect(path)
                except OSError:
                    s.connect(f"\0/tmp/.X11-unix/X{num}")  # the abstract socket Linux X servers also open
        else:
            socket.create_connection((host, 6000 + num), timeout=2.0).close()
    except OSError:
        return f"--gui: no X server answers on DISPLAY={disp}"
    return None


def _snapshot_dir(text: str | None) -> Path | None:
    """``--snapshots DIR``: created if missing (its parent must exist) and writable; else ValueError."""
    if text is None:
        return None
    from .cli import check_out_dir

    return check_out_dir(text, flag="--snapshots")


def main(argv=None) -> int:
    """``python -m rb_bullet.gait``: walk one robot in a test world and print the per-flip trace."""
    return run_main(_main, argv)


def _main(argv=None) -> int:
    import numpy as np

    from .cli import Parser, check_new_file, die, nonneg_int, pos_int
    from .core.config import JOINTS, POLICIES
    from .experiments import worlds
    from .sim.climber import ExecParams

    ap = Parser(prog="python -m rb_bullet.gait", description=main.__doc__)
    ap.add_argument("--world", default="floor", choices=worlds.WORLDS)
    ap.add_argument("--flips", type=pos_int, default=40, help="flip budget (default 40)")
    ap.add_argument("--seed", type=nonneg_int, default=0)
    ap.add_argument("--policy", default=POLICIES[0], choices=POLICIES)
    ap.add_argument("--joints", default=JOINTS[0], choices=JOINTS)
    ap.add_argument("--monitor", action="store_true",
                    help="measure peak torque, penetration and drift at every step (else they read n/a)")
    ap.add_argument("--snapshots", metavar="DIR", help="write a PNG per flip into DIR")
    ap.add_argument("--video", metavar="MP4", help="record an H.264 MP4 of the walk")
    ap.add_argument("--gui", action="store_true", help="open Bullet's GUI (needs a display)")
    args = ap.parse_args(argv)
    if args.snapshots is not None or args.video:
        from .media import recording  # noqa: F401  (imported while Ctrl-C still ends the command at once)
    interruptible()
    try:
        check_new_file(args.video, "--video", ".mp4")
        if args.video and args.snapshots and Path(args.video).resolve() == Path(args.snapshots).resolve():
            raise ValueError(f"--video and --snapshots name the same path, {args.video}")
        if args.gui and (why := display_problem()) is not None:
            raise ValueError(why)
        snap_dir = _snapshot_dir(args.snapshots)
    except ValueError as e:
        die(str(e))
    recorder = None
    on_flip = None
    if snap_dir is not None or args.video:
        from .media.recording import GaitRecorder
        try:
            recorder = GaitRecorder(snap_dir=snap_dir, video=args.video)
        except (OSError, RuntimeError) as e:  # the folder changed since the check, or no ffmpeg
            die(f"--video {args.video}: cannot start the video: {' '.join(str(e).split())}", code=1)
        on_flip = recorder.frame
    gait = worlds.study_gait(policy=args.policy, joints=args.joints)
    exe = ExecParams(monitor=args.monitor)
    try:
        c, gw = worlds.walk(args.world, args.seed, gait, exe, args.flips, gui=args.gui, on_flip=on_flip,
                            visual=recorder is not None)
    except KeyboardInterrupt:
        if recorder is not None:
            recorder.abort()
        raise
    errors = []
    try:
        print(f"world {gw.name}  seed {args.seed}  policy {args.policy}  joints {args.joints}  "
              f"goal {np.round(gw.goal, 2).tolist()}")
        for i, tr in enumerate(measured(c.trace, args.monitor)):
            print(f"{i:3d}  {tr.line()}")
        print(f"stop: {c.stop_reason}  flips {len(c.trace)}  sim steps {c.sim_steps}  "
              f"success {gw.success(c.pose)}  center {np.round(c.pose.p, 2).tolist()}")
    finally:
        if recorder is not None:
            errors = recorder.finish()
        c.world.close()
    sys.stdout.flush()
    if errors:
        die(errors[0], code=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
