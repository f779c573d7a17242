r"""Run a sweep: a grid of scenario runs (or a preset of the paper's matrix), resumable.

``rb-bullet sweep ...``, ``python -m rb_bullet.sweeps ...`` and ``python tools/sweep.py ...`` are this command:

    python tools/sweep.py --scenario tower --F 1,2.5,5,10,25 --B 3 --J 5 --seeds 10 --robots 100 \
        --out runs/tower-F [--workers 2 | --scheduler tcp://host:8786] [--quiet]
    python tools/sweep.py --preset table1 --seeds 10 --out runs/table1
    python tools/sweep.py --preset tower-F --scale 2.5 --seeds 10 --out runs/tower-F-x2.5
    python tools/sweep.py --preset tower-F --robot cube --seeds 10 --robots 100 --out runs/cube-tower-F
    python tools/sweep.py --list-presets

Each finished run is one file ``OUT/records/<run_id>.json``; a rerun of the
same command skips what is recorded (``--retry-errors`` reruns runs whose
simulation raised) and reruns any record file that does not parse.
``OUT/sweep.json`` keeps the history of the commands run into the folder and
the code's commit (two sweeps on one folder take turns to add to it). Keep one
folder per code version: a run id names the spec, not the code.

Bad input or a damaged sweep folder: one line on stderr, exit status 2.
Ctrl-C or SIGTERM: the workers are stopped, the finished runs stay recorded,
one line, exit status 130 (143); a worker whose driver was killed ends
within a second. Exit status 1 when the executor lost runs (a worker died).
"""
from __future__ import annotations

if __name__ == "__main__":  # Ctrl-C during the imports below: one line, no traceback
    from rb_bullet.startup import one_blas_thread, quiet_start_up
    quiet_start_up()
    one_blas_thread()   # the driver's own BLAS (its workers set one thread each)

import json  # noqa: E402
import signal  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

from .cli import FolderLock, Parser, check_out_dir, die, nonneg_int, pos_float, pos_int  # noqa: E402
from .core.checks import number  # noqa: E402
from .core.config import ACTIVE_LOADS, MAX_SEED, ScenarioError, parse_readings, registry  # noqa: E402
from .experiments import sweep  # noqa: E402
from .experiments.executors import MAX_WORKERS  # noqa: E402
from .startup import interruptible, run_main  # noqa: E402


def _list(kind, name):
    def parse(text: str) -> list:
        vals = []
        for part in text.split(","):
            part = part.strip()
            try:
                vals.append(kind(part))
            except Exception as e:  # argparse types raise ArgumentTypeError; show its message
                raise ValueError(f"--{name.replace('_', '-')}: {e}") from None
        if not vals:
            raise ValueError(f"--{name.replace('_', '-')}: empty list")
        return vals
    return parse


def _f(s):
    return pos_float(s)


def _b(s):
    return number(pos_float(s), lo=1.0, lo_open=True, shown=s)


def _robot(s):
    from .core.registry import ROBOTS

    if s not in ROBOTS:
        raise ValueError(f"unknown robot {s!r}; choose one of {', '.join(ROBOTS)}")
    return s


def parser() -> Parser:
    """The command's arguments."""
    ap = Parser(prog="rb-bullet sweep", description="Run a resumable grid of ReactiveBuild scenarios.")
    g = ap.add_argument_group("the grid")
    g.add_argument("--scenario", help=f"bundled scenario: {', '.join(registry())}")
    g.add_argument("--preset", help="a cell family of the paper's matrix (see --list-presets)")
    g.add_argument("--F", help="threshold forces, comma separated (> 0)")
    g.add_argument("--B", help="exponent bases, comma separated (> 1)")
    g.add_argument("--J", help="maximum recruit values, comma separated (integers >= 1)")
    g.add_argument("--gap", help="bridge gaps, comma separated (> 0, sphere radii)")
    g.add_argument("--seeds", type=pos_int, default=10, help="seeds 0 .. N-1 per cell (default 10)")
    g.add_argument("--seed-start", type=nonneg_int, default=0, help="first seed (default 0)")
    g.add_argument("--robots", type=pos_int, help="robot budget per run (default: the scenario file's)")
    g.add_argument("--scale", type=pos_float, default=1.0, help="multiply every F by this (default 1)")
    g.add_argument("--active", help="robots climbing at once, comma separated (integers >= 1; default: "
                                    "one at a time, the paper's loop; see docs/crowd.md)")
    g.add_argument("--bond-strength", help="bond strengths, comma separated (> 0, weights; default: "
                                           "unbreakable, the paper's bonds; see docs/bonds.md)")
    g.add_argument("--active-load", help=f"with --active, what climbers load: {', '.join(ACTIVE_LOADS)}, "
                                         "comma separated (default: the scenario's)")
    g.add_argument("--robot", help="robot kinds, comma separated (fireant3d, the default, or cube; see "
                                   "docs/robots.md)")
    g.add_argument("--environment", action="append", metavar="KEY=V1,V2",
                   help="[environment] keys, each a comma list (repeatable; every combination is a cell)")
    g.add_argument("--model", action="append", metavar="KEY=VALUE",
                   help="a reading of the paper for every run (repeatable; see docs/fidelity.md)")
    ap.add_argument("--out", metavar="DIR", help="sweep folder (records/ is created inside)")
    ex = ap.add_mutually_exclusive_group()
    ex.add_argument("--workers", type=pos_int, default=1, help="local worker processes (default 1: serial)")
    ex.add_argument("--scheduler", metavar="ADDRESS", help="run on this Dask scheduler")
    ap.add_argument("--retry-errors", action="store_true", help="rerun runs whose simulation raised")
    ap.add_argument("--dry-run", action="store_true", help="print the runs to do and exit")
    ap.add_argument("--list-presets", action="store_true", help="list the presets and exit")
    ap.add_argument("--quiet", action="store_true", help="no progress line or summary")
    return ap


def specs_from_args(args) -> list[sweep.RunSpec]:
    """The runs the arguments name (``ScenarioError`` naming a bad one)."""
    if args.seeds and args.seed_start + args.seeds - 1 > MAX_SEED:
        raise ScenarioError(f"--seed-start {args.seed_start} with --seeds {args.seeds} runs past the largest "
                            f"seed, 2**63-1")
    seeds = range(args.seed_start, args.seed_start + args.seeds)
    if args.preset and args.scenario:
        raise ScenarioError("give --scenario or --preset, not both")
    readings = parse_readings(args.model)
    lists = {}
    for name, kind in (("F", _f), ("B", _b), ("J", pos_int), ("gap", _f), ("bond_strength", pos_float),
                       ("active_load", str)):
        text = getattr(args, name)
        if text is not None:
            lists[name] = _list(kind, name)(text)
    active = None if args.active is None else _list(pos_int, "active")(args.active)
    robot = None if args.robot is None else _list(_robot, "robot")(args.robot)
    if args.preset:
        if args.environment:
            lists["environment"] = args.environment
        if lists:
            raise ScenarioError(f"--preset fixes the parameters; drop --{', --'.join(lists).replace('_', '-')}")
        return sweep.preset(args.preset, seeds, scale=args.scale, robots=args.robots, model=readings, active=active,
                            robot=robot)
    if not args.scenario:
        raise ScenarioError("name a --scenario or a --preset (or --list-presets)")
    return sweep.grid(args.scenario, seeds, robots=args.robots, scale=args.scale, model=readings, active=active,
                      robot=robot, environment=environments(args.environment), **lists)


def environments(items) -> list[dict] | None:
    """``--environment KEY=V1,V2`` items as the grid's environment axis: every combination of the keys' values."""
    if not items:
        return None
    axes = {}
    for item in items:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key or not text.strip():
            raise ScenarioError(f"--environment wants KEY=V1,V2, got {item!r}")
        if key in axes:
            raise ScenarioError(f"--environment {key} is given twice: give its values once, comma separated")
        axes[key] = [_value(v.strip()) for v in text.split(",")]
    from itertools import product

    return [dict(zip(axes, values)) for values in product(*axes.values())]


def _value(text: str):
    """A number where the text is one (an environment key's value), else the text."""
    try:
        return float(text)
    except ValueError:
        return text


def _git_rev() -> str | None:
    try:
        top = Path(__file__).resolve().parent.parent    # the checkout the package runs from, if it is one
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=top, capture_output=True, text=True, timeout=10)
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "rb_bullet"],
                               cwd=top, capture_output=True, text=True, timeout=10)
        return out.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "") if out.returncode == 0 else None
    except (OSError, subprocess.SubprocessError):
        return None


def _note(path: Path, entry: dict) -> None:
    """Append this command to the folder's history (``{"history": [...]}``, written atomically).

    Under a lock on the folder: two sweeps starting together both add their entry.
    """
    from .core.atomic import atomic_write

    with FolderLock(path.parent, wait=True):
        history = _history(path)
        atomic_write(path, json.dumps({"history": history + [entry]}, indent=1) + "\n")


def _history(path: Path) -> list:
    """The history entries in ``path`` (none when it is missing); SweepFolderError when it is not one."""
    if not path.exists():
        return []
    if not path.is_file():
        raise sweep.SweepFolderError(f"{path} is not a file: this is not a sweep folder")
    try:
        old = json.loads(path.read_text())
    except OSError as e:
        raise sweep.SweepFolderError(f"cannot read {path}: {e.strerror or e}") from None
    except (ValueError, RecursionError):
        raise sweep.SweepFolderError(f"{path} is not a sweep history (not JSON): move it away to rerun") from None
    if isinstance(old, dict) and isinstance(old.get("history"), list):
        return old["history"]
    if isinstance(old, dict) and "argv" in old:  # the single-entry form of older versions
        return [old]
    raise sweep.SweepFolderError(f"{path} is not a sweep history: move it away to rerun")


def _check_folder(out: Path) -> None:
    """The sweep folder's own entries: ``records`` a folder, ``sweep.json`` a readable history."""
    rec = out / "records"
    if rec.exists() and not rec.is_dir():
        raise sweep.SweepFolderError(f"{rec} exists and is not a folder: this is not a sweep folder")
    _history(out / "sweep.json")


class _Stop:
    """SIGTERM as Ctrl-C: the loop stops, the workers are stopped, the finished runs stay recorded.

    After ``ignore`` (the sweep is over, only its report is left) the signals
    stay ignored: the command exits next.
    """

    def __init__(self):
        self.signum = None
        self._ignored = False

    def __enter__(self):
        def handle(signum, frame):
            if self.signum is None:
                self.signum = signum
                raise KeyboardInterrupt
        self._old = {s: signal.signal(s, handle) for s in (signal.SIGINT, signal.SIGTERM)}
        return self

    def ignore(self) -> None:
        for s in self._old:
            signal.signal(s, signal.SIG_IGN)
        self._ignored = True

    def __exit__(self, *exc):
        if not self._ignored:
            for s, h in self._old.items():
                signal.signal(s, h)


def main(argv=None) -> int:
    """The sweep command; its exit status."""
    return run_main(_main, argv, "interrupted: nothing run")  # a Ctrl-C before the sweep started


def _main(argv=None) -> int:
    args = parser().parse_args(argv)
    if args.scheduler is not None and not args.scheduler.strip():
        die("--scheduler needs an address (tcp://host:port), got an empty one")
    if args.scheduler:
        import dask.distributed  # noqa: F401  (imported while Ctrl-C still ends the command at once)
    interruptible()
    if args.list_presets:
        for name, cells in sweep.PRESETS.items():
            print(f"{name:14s} " + "; ".join(", ".join(f"{k}={v}" for k, v in c.items()) for c in cells))
        return 0
    try:
        if args.workers > MAX_WORKERS:
            raise ScenarioError(f"--workers must be at most {MAX_WORKERS}, got {args.workers}")
        specs = specs_from_args(args)
        if args.dry_run:
            for s in specs:
                print(s.run_id, json.dumps(vars(s)))
            return 0
        if args.out is None:
            raise ScenarioError("--out DIR is required")
        if args.out == "":
            raise ScenarioError("--out needs a folder name, got an empty one")
        out = Path(args.out)
        if out.exists() and not out.is_dir():
            raise ScenarioError(f"--out {out} exists and is not a folder")
        if not out.resolve().parent.is_dir():
            raise ScenarioError(f"--out {out}: parent folder {out.resolve().parent} does not exist")
        if out.is_dir():
            _check_folder(out)
    except (ScenarioError, ValueError) as e:
        die(str(e))
    client = None
    if args.scheduler:  # connect before anything is written: a bad address leaves no folder behind
        try:
            from dask.distributed import Client
            client = Client(args.scheduler, timeout="20s")
        except Exception as e:  # noqa: BLE001 - one line, whatever went wrong
            die(f"cannot connect to the Dask scheduler {args.scheduler}: {' '.join(str(e).split())}")
    try:
        check_out_dir(str(out))
        store = sweep.RecordStore(out)
        check_out_dir(str(store.dir), flag="--out records")
        _note(out / "sweep.json", {"argv": sys.argv[1:] if argv is None else list(argv), "code": _git_rev(),
                                   "runs": len(specs), "started": time.strftime("%Y-%m-%dT%H:%M:%S")})
        _, corrupt = store.scan()
    except ValueError as e:  # SweepFolderError too
        die(str(e))
    except OSError as e:
        die(f"--out {out}: {e.strerror or e}")
    if corrupt and not args.quiet:
        names = ", ".join(f"{c}.json" for c in corrupt[:3]) + (", ..." if len(corrupt) > 3 else "")
        print(f"warning: {len(corrupt)} record(s) in {store.dir} did not parse and are run again: {names}",
              file=sys.stderr)
    with _Stop() as stop:
        try:
            if client is not None:
                executor = sweep.dask_executor(client)
            elif args.workers > 1:
                executor = sweep.local_executor(args.workers)
            else:
                executor = sweep.SerialExecutor()
            with executor:
                rep = sweep.execute(specs, executor, store, progress=sweep.progress_bar(args.quiet),
                                    retry_errors=args.retry_errors)
            stop.ignore()  # done: a signal now must not turn the report into "interrupted"
        except KeyboardInterrupt:
            stop.ignore()
            print("interrupted: finished runs are recorded; rerun the command to resume", file=sys.stderr)
            return 128 + (stop.signum or signal.SIGINT)
        except sweep.SweepFolderError as e:
            die(str(e))
        except OSError as e:  # a record that cannot be written (a full disk, a folder gone)
            die(f"cannot write a record in {store.dir}: {e.strerror or e}", code=1)
        finally:
            if client is not None:
                client.close()
    if not args.quiet:
        print(f"{rep.total} runs: {rep.ran} ran ({rep.errors} raised, recorded), {rep.skipped} already done, "
              f"{rep.lost} lost; {rep.wall_s:.1f} s; records in {store.dir}/")
    return 1 if rep.lost else 0


if __name__ == "__main__":
    raise SystemExit(main())
