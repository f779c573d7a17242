"""The scenario command's run for a lattice robot (``core.robots``' ``cube``): build, write, replay for media.

The build is planned engine-free (``sim.cube_build``, ``core.lattice_build``)
and written as any run's files are (``core.output.write``: ``summary.json``,
``growth.csv``, ``structure.json`` and ``pivots.json``, the summary last).
With ``--video`` or ``--snapshot`` the run is then replayed in Bullet, every
pivot a driven hinge at its edge (``sim.cube_replay``), and filmed
(``media.cube_video``); a media failure is reported after the data are
written (exit status 1), as FireAnt3D's command does.
"""
from __future__ import annotations

import sys
from pathlib import Path


def check_media(sc, media: tuple[str, ...]) -> None:
    """Raise ``ScenarioError`` for media the replay cannot make of ``sc`` (the robot's ``media_check``)."""
    from .core.config import ScenarioError

    e = sc.environment
    if e.far_yaw != 0.0 or e.far_offset != 0.0:
        # the replay puts every module on one lattice; a misaligned bridge has two (core.lattice_pair)
        raise ScenarioError(f"--{media[0]}: the replay puts every module on one lattice; a bridge with "
                            "far_yaw or far_offset is not replayed yet (run it without them)")


def run(sc, gait, out: Path, args, exiting: bool = False) -> int:
    """Build ``sc`` with cube modules, write its files into ``out``, then its media; the exit status."""
    from .cli import die
    from .core import output
    from .scenario import _progress_bar
    from .sim import build

    bar = _progress_bar(args.quiet, sc.robots)
    progress = None if bar is None else (lambda done, total: bar.update(done - bar.n))
    try:
        res = build.run(sc, progress=progress)
    finally:
        if bar is not None:
            bar.close()
    output.write(res, out)
    errors = _media_interruptible(res, args, out) if (args.video or args.snapshot) else []
    if errors:
        die(f"{errors[0]}; the run's files were written to {out}/", code=1)
    if not args.quiet:
        s = res.summary()
        line = (f"{sc.name} (cube): {s['robots']} modules, {sc.metric} {s[sc.metric]:.2f}, "
                f"peak stress {s['peak_stress']:.1f}")
        if sc.structure == "bridge":
            line += f", crossed: {s['crossed']}" + (f" with {s['robots_to_cross']} modules" if s["crossed"] else "")
        reasons = ", ".join(f"{k} {v}" for k, v in s["stop_reasons"].items())
        media = "".join(f" and {p}" for p in (args.video, args.snapshot) if p)
        print(f"{line}; stops: {reasons}; {s['wall_s']:.1f} s; wrote {out}/{media}")
    return 0


def _media_interruptible(res, args, out: Path) -> list[str]:
    """``_media`` with SIGINT and SIGTERM ending it cleanly: the partial video removed, one line, 130 or 143.

    The data are written by then, so an interrupt says so instead of the command's "nothing written".
    """
    import signal

    def stop(signum, frame):
        raise KeyboardInterrupt(signum)

    old = {s: signal.signal(s, stop) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        return _media(res, args)
    except KeyboardInterrupt as e:
        signum = e.args[0] if e.args else signal.SIGINT
        for s in old:
            signal.signal(s, signal.SIG_IGN)
        print(f"interrupted: the run's files were written to {out}/; the media were not", file=sys.stderr)
        sys.stdout.flush()
        raise SystemExit(128 + int(signum)) from None
    finally:
        for s, h in old.items():
            if signal.getsignal(s) is stop:
                signal.signal(s, h)


def _media(res, args) -> list[str]:
    """Replay the run's pivots in Bullet: the video of the modules pivoting, and a still of the end."""
    from .media.camera import Camera, CameraSpec
    from .media.cube_video import record_replay
    from .media.frames import snapshot
    from .sim import cube_replay
    from .sim.world import World

    modules = cube_replay.modules_of(res)
    origin = tuple(res.lattice.origin)
    errors: list[str] = []
    with World(res.layout.env, visual=True) as world:
        if args.video:
            replayed, errors = record_replay(None, modules, video=args.video, size=args.video_size,
                                             max_frames=1500, origin=origin, world=world)
        else:
            replayed = cube_replay.replay(None, modules, origin=origin, world=world)
        if not replayed.ok:
            print("warning: the Bullet replay of the pivots did not land every one cleanly", file=sys.stderr)
        if args.snapshot:
            w, h = args.video_size
            cam = Camera(CameraSpec(width=w, height=h, follow=False))
            pts = cube_replay.run_points(modules, origin)
            try:
                snapshot(world, args.snapshot, cam, f"{res.scenario.name}: {len(res.cells)} modules", points=pts)
            except Exception as e:  # noqa: BLE001 - the data are written; say what failed
                errors.append(f"--snapshot {args.snapshot}: {' '.join(str(e).split())}")
    return errors
