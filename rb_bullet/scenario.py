"""The command ``python -m rb_bullet.scenario``: run a scenario and write its outputs.

    python -m rb_bullet.scenario tower [--robots 100] [--F 10] [--B 3] [--J 5] [--seed 0] [--out DIR]
    python -m rb_bullet.scenario bridge --gap 25
    python -m rb_bullet.scenario --scenario-file my.toml
    python -m rb_bullet.scenario --list
    python -m rb_bullet.scenario tower --robots 20 --view      # also structure.glb and view.html

Bad input gets one line on stderr and exit status 2; nothing is written then
(every output path is checked before the run starts). Ctrl-C (SIGINT) or
SIGTERM stops the run after the current flip: the robots finished so far are
written (``"interrupted": true``, ``"end": "interrupted"`` in the summary),
with the video of them, and the exit status is 130 (143 for SIGTERM); nothing
is ever half-written. The output folder is locked while a run writes there: a
second run on it gets one line and exit status 2. The data files are written
before the media; a video or still that cannot be written is one line and
exit status 1, the data kept.
"""
from __future__ import annotations

if __name__ == "__main__":  # Ctrl-C during the imports below: one line, no traceback
    from .startup import one_blas_thread, quiet_start_up
    quiet_start_up()
    one_blas_thread()   # before numpy loads: the truss's vectors are too small for BLAS threads

import argparse  # noqa: E402
import importlib  # noqa: E402
import logging  # noqa: E402
import signal  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

from .cli import (  # noqa: E402
    FolderLock,
    Parser,
    check_new_file,
    check_out_dir,
    die,
    finite_float,
    nonneg_int,
    pos_float,
    pos_int,
)
from .core.config import (  # noqa: E402
    BRIDGE_ONLY,
    DEFAULTS,
    JOINTS,
    PARAMETERS,
    POLICIES,
    READINGS,
    Scenario,
    ScenarioError,
    describe,
    get,
    load,
    parse_readings,
    registry,
)
from .core.crowd import ACTIVE_LOADS, MAX_ACTIVE  # noqa: E402
from .core.output import IMAGE_SUFFIXES  # noqa: E402
from .core.registry import ROBOTS  # noqa: E402
from .startup import interruptible, run_main  # noqa: E402


def _progress_bar(quiet: bool, total: int):
    """A progress bar over the robots (tqdm, on stderr), or None when quiet or stderr is not a terminal."""
    if quiet or not sys.stderr.isatty():
        return None
    from tqdm import tqdm

    return tqdm(total=total, unit="robot", file=sys.stderr, dynamic_ncols=True)


def _size(text: str) -> tuple[int, int]:
    """``WxH`` -> (W, H): even integers from 16 to 4096 (H.264 with yuv420p needs even sizes)."""
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a size WxH: {text!r}") from None
    if not (16 <= w <= 4096 and 16 <= h <= 4096 and w % 2 == 0 and h % 2 == 0):
        raise argparse.ArgumentTypeError(f"width and height must be even, 16..4096, got {text}")
    return w, h


def parser() -> Parser:
    """The command's argument parser."""
    ap = Parser(prog="python -m rb_bullet.scenario",
                                 description="Run a ReactiveBuild scenario in PyBullet (FireAnt3D robots, or --robot).")
    ap.add_argument("name", nargs="?", help=f"bundled scenario: {', '.join(registry())} (--list)")
    ap.add_argument("--scenario-file", metavar="PATH", help="run your own scenario file (TOML)")
    ap.add_argument("--list", action="store_true", help="list the bundled scenarios and exit")
    ap.add_argument("--robots", type=pos_int, help="robots to add (bridge: the most)")
    ap.add_argument("--F", type=pos_float, help="threshold force F (> 0)")
    ap.add_argument("--B", type=finite_float, help="exponent base B (> 1)")
    ap.add_argument("--J", type=pos_int, help="maximum recruit value J (integer >= 1)")
    ap.add_argument("--bond-strength", type=pos_float, metavar="S",
                    help="bonds whose stress exceeds S break and what they held falls (a stress, as structure.json's; "
                         "default: unbreakable, the paper)")
    ap.add_argument("--gap", type=pos_float, help="bridge gap width, in sphere radii")
    ap.add_argument("--seed", type=nonneg_int, help="random seed (>= 0)")
    ap.add_argument("--out", metavar="DIR", help="output folder (default runs/<scenario>-s<seed>)")
    ap.add_argument("--video", metavar="MP4", help="record a browser-playable H.264 MP4")
    ap.add_argument("--video-size", type=_size, default=(320, 240), metavar="WxH",
                    help="video frame size, even numbers (default 320x240; larger costs more time)")
    ap.add_argument("--snapshot", metavar="PNG", help="write a still of the final structure (.png or .jpg)")
    ap.add_argument("--view", action="store_true",
                    help="also write structure.glb (glTF 2.0) and view.html (opens offline) into the output folder")
    ap.add_argument("--policy", choices=POLICIES,
                    help=f"flip choice (default: the scenario's model.policy, {POLICIES[0]})")
    ap.add_argument("--model", action="append", metavar="KEY=VALUE",
                    help="a reading of the paper (repeatable): " + "; ".join(
                        f"{k} = {' | '.join(v)} (default {DEFAULTS[k]})" for k, v in READINGS.items())
                    + "; or a number: " + ", ".join(f"{k} (default {v[0]})" for k, v in PARAMETERS.items())
                    + " (docs/fidelity.md)")
    ap.add_argument("--joints", choices=JOINTS,
                    help=f"pivot joints (default: the scenario's model.joints, {JOINTS[0]}); as --model joints=...")
    ap.add_argument("--active", type=pos_int, metavar="K",
                    help=f"robots climbing at once, 1..{MAX_ACTIVE} (default: one at a time, the paper's loop; "
                    "given, the outputs gain active, sim_time, waits and t)")
    ap.add_argument("--active-load", choices=ACTIVE_LOADS,
                    help="active robots' weight in the truss: at their bonded contacts, or none "
                    f"(default {ACTIVE_LOADS[0]})")
    ap.add_argument("--robot", choices=ROBOTS,
                    help=f"the robot (default: the scenario's [robot] kind, {ROBOTS[0]}; see docs/robots.md)")
    ap.add_argument("--quiet", action="store_true", help="no progress bar or summary")
    return ap


def main(argv=None) -> int:
    """Run the command; returns the exit status (0; 1 when media failed; 2 for bad input; 130 or 143 interrupted)."""
    # a Ctrl-C that reaches here came before the build started (or is a second one while writing nothing)
    return run_main(_main, argv, "interrupted: nothing written")


def _main(argv=None) -> int:
    ap = parser()
    # argparse's own errors exit 2 with a usage line and one error line
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(message)s")
    if args.list:
        for name, path in registry().items():
            print(f"{name:12s} {describe(path)}")
        return 0
    try:
        if args.scenario_file and args.name:
            raise ScenarioError("give a scenario name or --scenario-file, not both")
        if args.scenario_file is not None:
            sc = load(args.scenario_file)
        elif args.name:
            sc = get(args.name)
        else:
            raise ScenarioError(f"name a scenario ({', '.join(registry())}) or use --scenario-file or --list")
        readings = parse_readings(args.model)
        for key in ("policy", "joints"):   # the flags that set a reading, as --model KEY=... does
            flag = getattr(args, key)
            if flag is not None:
                if readings.get(key, flag) != flag:
                    raise ScenarioError(f"--{key} {flag} and --model {key}={readings[key]} disagree: give one")
                readings[key] = flag
        for key in sorted(set(readings) & set(BRIDGE_ONLY)):
            if sc.structure != "bridge":
                raise ScenarioError(f"--model {key} applies to a bridge only, not a {sc.structure}")
        sc = sc.with_overrides(robots=args.robots, F=args.F, B=args.B, J=args.J, gap=args.gap, seed=args.seed,
                               model=readings, active=args.active, active_load=args.active_load,
                               bond_strength=args.bond_strength, robot=args.robot)
        if args.active_load is not None and sc.active is None:
            raise ScenarioError("--active-load applies to several robots at once: give --active K too")
        kind = ROBOTS.get(sc.robot)
        kind.validate(sc)
        media = tuple(f for f in ("video", "snapshot", "view") if getattr(args, f))
        for flag in media:
            if flag not in kind.media:
                raise ScenarioError(f"--{flag} is not made for the {sc.robot} robot (it makes "
                                    f"{', '.join('--' + m for m in kind.media) or 'no media'})")
        kind.validate_media(sc, media)
        from .core.layout import layout
        layout(sc)  # validates the geometry (a goal inside the environment) before anything is written
        # every check before anything is created: bad input leaves no folder behind
        _check_media(args, f"runs/{sc.name}-s{sc.seed}" if args.out is None else args.out)
        gait = sc.model.gait()
        # what the run needs, imported while Ctrl-C still ends the command at once (nothing is created yet)
        for name in (".core.output", ".sim.build") + ((".media.recording",) if args.video or args.snapshot else ()):
            importlib.import_module(name, __package__)
        interruptible()
        if args.out is None:
            out = check_out_dir(f"runs/{sc.name}-s{sc.seed}", parents=True)
        else:
            out = check_out_dir(args.out)
        lock = FolderLock(out)
    except ValueError as e:  # ScenarioError too
        die(str(e))
    with lock:  # the robot's own run (core.robots): FireAnt3D's is run_fireant3d
        return kind.commander()(sc, gait, out, args, exiting=argv is None)


def _check_media(args, out: str) -> None:
    """The media paths: each one's folder exists and can be written, the right extension, all different paths."""
    if args.video and args.snapshot and Path(args.video).resolve() == Path(args.snapshot).resolve():
        raise ValueError(f"--video and --snapshot name the same file, {args.video}")
    check_new_file(args.video, "--video", ".mp4")
    check_new_file(args.snapshot, "--snapshot", IMAGE_SUFFIXES)
    for flag, path in (("--video", args.video), ("--snapshot", args.snapshot)):
        if path and out and Path(path).resolve() == Path(out).resolve():
            raise ValueError(f"{flag} and the output folder name the same path, {path}")


class _Stop:
    """SIGINT and SIGTERM as a request to stop, honoured between flips and between robots.

    The first signal only sets ``signum``; the build's hooks call ``check`` at
    points where the result is consistent (every robot in ``rows`` has joined
    and been solved), so what was finished can still be written. A second
    signal stops at once. Once ``ignore`` was called (the results are being
    written), ``keep_ignoring`` leaves the signals ignored after the block:
    the command only reports and exits then, and a Ctrl-C must not turn a
    written run into an "interrupted: nothing written".
    """

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self, keep_ignoring: bool = False):
        self.signum: int | None = None
        self.keep_ignoring = keep_ignoring
        self._ignored = False
        self._old: dict = {}

    def _handle(self, signum, frame):
        if self.signum is not None:
            raise KeyboardInterrupt
        self.signum = signum

    def __enter__(self) -> "_Stop":
        for s in self.SIGNALS:
            try:
                self._old[s] = signal.signal(s, self._handle)
            except ValueError:  # not the main thread: Ctrl-C stays a plain KeyboardInterrupt
                pass
        return self

    def check(self, *_) -> None:
        if self.signum is not None:
            raise KeyboardInterrupt

    def ignore(self) -> None:
        """No more signals (while the results are written)."""
        for s in self._old:
            signal.signal(s, signal.SIG_IGN)
        self._ignored = True

    def __exit__(self, *exc) -> None:
        if self._ignored and self.keep_ignoring:
            return
        for s, h in self._old.items():
            signal.signal(s, h)


def _write_view(sc: Scenario, out: Path) -> list[str]:
    """``--view``: structure.glb and view.html beside the data (after it); the errors as one-line messages."""
    from .core.layout import layout
    from .view import write_view

    try:
        write_view(out, env=layout(sc).env)
    except (OSError, ValueError) as e:
        return [f"--view: {' '.join(str(e).split())}"]
    return []


def _write(output, res, out: Path, rec) -> None:
    """Write the run's files; a folder that can no longer be written (a full disk, removed) is one line, exit 1."""
    try:
        output.write(res, out)
    except OSError as e:
        if rec is not None:
            rec.abort()
        die(f"cannot write the run's files in {out}/: {e.strerror or e}", code=1)


def _complete(res) -> bool:
    """Whether ``res`` is consistent: each robot in ``rows`` joined, the truss and zones solved with it."""
    return (res is not None and len(res.rows) > 0
            and res.structure.n_robots + res.robots_lost == len(res.rows)
            and res.structure.n_robots == len(res.robot_info))


def run_fireant3d(sc: Scenario, gait, out: Path, args, exiting: bool = False) -> int:
    """FireAnt3D's run: build, write the data, then the media; ``exiting``: the process ends after (the command)."""
    from .core import output
    from .sim import build

    rec = None
    seen = {}
    t0 = time.perf_counter()
    with _Stop(keep_ignoring=exiting) as stop:  # a signal only asks to stop: the recorder's files are cleaned up
        if args.video or args.snapshot:
            from .media.recording import BuildRecorder
            try:
                rec = BuildRecorder(video=args.video, snapshot=args.snapshot, scenario=sc, size=args.video_size)
            except (OSError, RuntimeError) as e:  # the folder changed since the check, or no ffmpeg
                die(f"--video {args.video}: cannot start the video: {' '.join(str(e).split())}", code=1)
        bar = _progress_bar(args.quiet, sc.robots)
        progress = None if bar is None else (lambda done, total: bar.update(done - bar.n))

        def on_flip(c, res, world):
            seen["res"] = res
            if rec is not None:
                rec.on_flip(c, res, world)
            stop.check()

        def on_robot(res, world):
            seen["res"] = res
            if rec is not None:
                rec.on_robot(res, world)
            stop.check()

        hooks = {"on_flip": on_flip, "on_robot": on_robot}
        if rec is not None:
            hooks["on_end"] = rec.on_end
            hooks["on_fall"] = rec.on_fall
        try:
            res = build.run(sc, gait=gait, progress=progress, visual=rec is not None, **hooks)
        except KeyboardInterrupt:
            stop.ignore()
            if bar is not None:
                bar.close()
            code = 128 + (stop.signum or signal.SIGINT)
            res = seen.get("res")
            if not _complete(res):
                if rec is not None:
                    rec.abort()
                print("interrupted: nothing written", file=sys.stderr)
                return code
            res.interrupted = True
            res.end = "interrupted"
            res.wall_s = time.perf_counter() - t0
            _write(output, res, out, rec)  # the data first, then the media
            msg = f"interrupted: wrote the {len(res.rows)} robots finished to {out}/"
            if rec is not None:
                written, errors = rec.finish()
                if args.video and Path(args.video) in written:
                    msg += f" and their video to {args.video}"
                if errors:
                    msg += f"; {errors[0]}"
            print(msg, file=sys.stderr)
            return code
        if bar is not None:
            bar.close()
        stop.ignore()  # the run is complete: write it all
        _write(output, res, out, rec)
        errors = rec.finish()[1] if rec is not None else []
        if args.view:
            errors += _write_view(sc, out)
    if errors:
        die(f"{errors[0]}; the run's files were written to {out}/", code=1)
    if not args.quiet:
        s = res.summary()
        line = f"{sc.name}: {s['robots']} robots, {sc.metric} {s[sc.metric]:.2f}, peak stress {s['peak_stress']:.1f}"
        if sc.structure == "bridge":
            line += f", crossed: {s['crossed']}" + (f" with {s['robots_to_cross']} robots" if s["crossed"] else "")
        if "active" in s:
            line += f", {s['active']} active: sim time {s['sim_time']:.1f} tau, {s['waits']} waits"
        if "bond_strength" in s:
            line += (f", bonds broken {s['bonds_broken']}, collapses {s['collapses']}, "
                     f"robots lost {s['robots_lost']}")
        reasons = ", ".join(f"{k} {v}" for k, v in s["stop_reasons"].items())
        print(f"{line}; stops: {reasons}; {s['wall_s']:.1f} s; wrote {out}/")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
