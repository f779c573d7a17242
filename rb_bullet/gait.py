"""The command ``python -m rb_bullet.gait``: walk one robot in a test world and print its flips.

    python -m rb_bullet.gait --world wall --flips 20 [--seed S] [--snapshots DIR] [--video walk.mp4]

The gait itself is ``sim.climber``; the test worlds are ``experiments.worlds``.
Bad input gets one line on stderr and exit status 2.
"""
from __future__ import annotations

import sys

import numpy as np

from .core.config import JOINTS, POLICIES, GaitParams
from .sim.climber import ExecParams


def main(argv=None) -> int:
    """``python -m rb_bullet.gait``: walk one robot in a test world and print the per-flip trace."""
    from .cli import Parser, check_new_file, die, nonneg_int, pos_int
    from .experiments import worlds

    ap = Parser(prog="python -m rb_bullet.gait", description=main.__doc__)
    ap.add_argument("--world", default="floor", choices=worlds.WORLDS)
    ap.add_argument("--flips", type=pos_int, default=40, help="flip budget (default 40)")
    ap.add_argument("--seed", type=nonneg_int, default=0)
    ap.add_argument("--policy", default=POLICIES[0], choices=POLICIES)
    ap.add_argument("--joints", default=JOINTS[0], choices=JOINTS)
    ap.add_argument("--monitor", action="store_true", help="check penetration and drift at every step")
    ap.add_argument("--snapshots", metavar="DIR", help="write a PNG per flip into DIR")
    ap.add_argument("--video", metavar="MP4", help="record an H.264 MP4 of the walk")
    ap.add_argument("--gui", action="store_true", help="open Bullet's GUI (needs a display)")
    args = ap.parse_args(argv)
    snap_dir = None
    try:
        check_new_file(args.video, "--video", ".mp4")
    except ValueError as e:
        die(str(e))
    if args.snapshots:
        from pathlib import Path
        snap_dir = Path(args.snapshots)
        if not snap_dir.parent.is_dir():
            die(f"--snapshots: parent folder {snap_dir.parent} does not exist")
        if snap_dir.exists() and not snap_dir.is_dir():
            die(f"--snapshots {snap_dir} exists and is not a folder")
        snap_dir.mkdir(exist_ok=True)
    recorder = None
    on_flip = None
    if snap_dir is not None or args.video:
        from .media.recording import GaitRecorder
        recorder = GaitRecorder(snap_dir=snap_dir, video=args.video)
        on_flip = recorder.frame
    gait = GaitParams(policy=args.policy, joints=args.joints)
    exe = ExecParams(monitor=args.monitor)
    c, gw = worlds.walk(args.world, args.seed, gait, exe, args.flips, gui=args.gui, on_flip=on_flip,
                 visual=recorder is not None)
    try:
        print(f"world {gw.name}  seed {args.seed}  policy {args.policy}  joints {args.joints}  "
              f"goal {np.round(gw.goal, 2).tolist()}")
        for i, tr in enumerate(c.trace):
            print(f"{i:3d}  {tr.line()}")
        print(f"stop: {c.stop_reason}  flips {len(c.trace)}  sim steps {c.sim_steps}  "
              f"success {gw.success(c.pose)}  center {np.round(c.pose.p, 2).tolist()}")
    finally:
        if recorder is not None:
            recorder.close(c)
        c.world.close()
    sys.stdout.flush()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
