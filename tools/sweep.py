r"""Run a sweep: a grid of scenario runs (or a preset of the paper's matrix), resumable.

    python tools/sweep.py --scenario tower --F 1,2.5,5,10,25 --B 3 --J 5 --seeds 10 --robots 100 \
        --out runs/sweeps/tower-F [--workers 2 | --scheduler tcp://host:8786] [--quiet]
    python tools/sweep.py --preset table1 --seeds 10 --out runs/sweeps/table1
    python tools/sweep.py --preset tower-F --scale 2.5 --seeds 10 --out runs/sweeps/tower-F-x2.5
    python tools/sweep.py --list-presets

Each finished run is one file ``OUT/records/<run_id>.json``; a rerun of the
same command skips what is recorded (``--retry-errors`` reruns runs whose
simulation raised). ``OUT/sweep.json`` keeps the history of the commands run
into the folder and the code's commit. Keep one folder per code version: a run
id names the spec, not the code. Bad input: one line on stderr, exit status 2.
"""
from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

from rb_bullet.cli import Parser, die, nonneg_int, pos_float, pos_int
from rb_bullet.core.checks import number
from rb_bullet.core.config import ScenarioError, parse_readings
from rb_bullet.experiments import sweep


def _list(kind, name):
    def parse(text: str) -> list:
        vals = []
        for part in text.split(","):
            part = part.strip()
            try:
                vals.append(kind(part))
            except Exception as e:  # argparse types raise ArgumentTypeError; show its message
                raise ValueError(f"--{name}: {e}") from None
        if not vals:
            raise ValueError(f"--{name}: empty list")
        return vals
    return parse


def _f(s):
    return pos_float(s)


def _b(s):
    return number(pos_float(s), lo=1.0, lo_open=True, shown=s)


def parser() -> Parser:
    ap = Parser(prog="tools/sweep.py", description="Run a resumable grid of ReactiveBuild scenarios.")
    g = ap.add_argument_group("the grid")
    g.add_argument("--scenario", help="bundled scenario: tower, chain, cantilever, bridge")
    g.add_argument("--preset", help="a cell family of the paper's matrix (see --list-presets)")
    g.add_argument("--F", help="threshold forces, comma separated (> 0)")
    g.add_argument("--B", help="exponent bases, comma separated (> 1)")
    g.add_argument("--J", help="maximum recruit values, comma separated (integers >= 1)")
    g.add_argument("--gap", help="bridge gaps, comma separated (> 0, sphere radii)")
    g.add_argument("--seeds", type=nonneg_int, default=10, help="seeds 0 .. N-1 per cell (default 10)")
    g.add_argument("--seed-start", type=nonneg_int, default=0, help="first seed (default 0)")
    g.add_argument("--robots", type=pos_int, help="robot budget per run (default: the scenario file's)")
    g.add_argument("--scale", type=pos_float, default=1.0, help="multiply every F by this (default 1)")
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
    seeds = range(args.seed_start, args.seed_start + args.seeds)
    if args.preset and args.scenario:
        raise ScenarioError("give --scenario or --preset, not both")
    readings = parse_readings(args.model)
    lists = {}
    for name, kind in (("F", _f), ("B", _b), ("J", pos_int), ("gap", _f)):
        text = getattr(args, name)
        if text is not None:
            lists[name] = _list(kind, name)(text)
    if args.preset:
        if lists:
            raise ScenarioError(f"--preset fixes the parameters; drop --{', --'.join(lists)}")
        return sweep.preset(args.preset, seeds, scale=args.scale, robots=args.robots, model=readings)
    if not args.scenario:
        raise ScenarioError("name a --scenario or a --preset (or --list-presets)")
    return sweep.grid(args.scenario, seeds, robots=args.robots, scale=args.scale, model=readings, **lists)


def _git_rev() -> str | None:
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=Path(__file__).resolve().parent,
                             capture_output=True, text=True, timeout=10)
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "rb_bullet"],
                               cwd=Path(__file__).resolve().parent, capture_output=True, text=True, timeout=10)
        return out.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "") if out.returncode == 0 else None
    except (OSError, subprocess.SubprocessError):
        return None


def _note(path: Path, entry: dict) -> None:
    """Append this command to the folder's history (``{"history": [...]}``, written atomically)."""
    from rb_bullet.core.atomic import atomic_write

    history = []
    try:
        old = json.loads(path.read_text())
        history = old.get("history", [old] if "argv" in old else [])
    except (OSError, ValueError, AttributeError):
        pass
    atomic_write(path, json.dumps({"history": history + [entry]}, indent=1) + "\n")


def main(argv=None) -> int:
    args = parser().parse_args(argv)
    if args.list_presets:
        for name, cells in sweep.PRESETS.items():
            print(f"{name:14s} " + "; ".join(", ".join(f"{k}={v}" for k, v in c.items()) for c in cells))
        return 0
    try:
        specs = specs_from_args(args)
        if args.dry_run:
            for s in specs:
                print(s.run_id, json.dumps(vars(s)))
            return 0
        if args.out is None:
            raise ScenarioError("--out DIR is required")
        out = Path(args.out)
        if out.exists() and not out.is_dir():
            raise ScenarioError(f"--out {out} exists and is not a folder")
        if not out.resolve().parent.is_dir():
            raise ScenarioError(f"--out {out}: parent folder {out.resolve().parent} does not exist")
    except (ScenarioError, ValueError) as e:
        die(str(e))
    client = None
    if args.scheduler:  # connect before anything is written: a bad address leaves no folder behind
        try:
            from dask.distributed import Client
            client = Client(args.scheduler, timeout="20s")
        except Exception as e:  # noqa: BLE001 - one line, whatever went wrong
            die(f"cannot connect to the Dask scheduler {args.scheduler}: {' '.join(str(e).split())}")
    store = sweep.RecordStore(out)
    _note(out / "sweep.json", {"argv": sys.argv[1:] if argv is None else list(argv), "code": _git_rev(),
                               "runs": len(specs), "started": time.strftime("%Y-%m-%dT%H:%M:%S")})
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
    except KeyboardInterrupt:
        print("interrupted: finished runs are recorded; rerun the command to resume", file=sys.stderr)
        return 130
    finally:
        if client is not None:
            client.close()
    if not args.quiet:
        print(f"{rep.total} runs: {rep.ran} ran ({rep.errors} raised, recorded), {rep.skipped} already done, "
              f"{rep.lost} lost; {rep.wall_s:.1f} s; records in {store.dir}/")
    return 1 if rep.lost else 0


if __name__ == "__main__":
    raise SystemExit(main())
