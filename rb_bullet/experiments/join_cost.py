"""The cost of each join as a structure grows: one long run, a record line per robot.

    python tools/join_cost.py --robots 3000 --seed 7 --record runs/cost3000.jsonl --out runs/tower3000
    python tools/join_cost.py --plot docs/records/join_cost.jsonl.gz --png docs/join_cost.png

A run (the ``tower`` scenario, F=10 B=3 J=5 unless ``--scenario`` says
otherwise) appends one JSON line per joined robot to ``--record`` as it
goes, so a run stopped early still leaves its rows: ``n``, ``wall_s`` (that
robot's spawn, climb and join), ``truss_s`` and ``cpu_s`` (the process's CPU
seconds for it), ``iterations`` and ``unknowns`` of its truss solve, and
``maxrss_mib`` (the process's peak resident size so far). The last line,
``{"end": ...}``, gives the run's wall time, peak memory and the load
average. ``--truss cg`` solves the truss as below
``truss_factor.FACTOR_FROM`` at every size (conjugate gradients, no factor
kept across joins): the solver before the factor, for a comparison in one
sitting; ``--factor-from`` moves the size from which the factor is kept.
``--out`` writes the run's own files there (as ``scenario --out``).
``--plot`` reads such records (plain or gzipped JSON lines) and draws the
per-join cost against n, in windows of ``--window`` robots; it runs no
simulation.
"""
from __future__ import annotations

import gzip
import json
import os
import resource
import statistics
import sys
import time
from pathlib import Path

from ..cli import FIGURE_SUFFIXES, Parser, check_new_dir, check_new_file, nonneg_int, pos_int

#: The default record and figure paths (their folders are made; an explicit path's must exist).
RECORD, PNG = Path("runs/join_cost.jsonl"), Path("docs/join_cost.png")


def _maxrss_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0   # Linux: KiB


def run(args) -> int:
    """Grow the structure join by join and record each join's cost, split by part."""
    from ..core import config, output, truss_factor
    from ..sim import build

    if args.truss == "cg":
        truss_factor.FACTOR_FROM = 10 ** 12
    elif args.factor_from is not None:
        truss_factor.FACTOR_FROM = args.factor_from

    try:
        sc = config.get(args.scenario).with_overrides(robots=args.robots, seed=args.seed)
    except ValueError as exc:
        print(f"join_cost.py: {exc}", file=sys.stderr)
        return 2
    state = {"fem": 0.0, "cpu": time.process_time()}
    try:
        args.record.parent.mkdir(parents=True, exist_ok=True)
        fh = open(args.record, "w")
    except OSError as exc:
        print(f"join_cost.py: cannot write the record {args.record}: {exc.strerror}", file=sys.stderr)
        return 2
    with fh:
        def on_robot(res, world):
            row, cpu = res.rows[-1], time.process_time()
            line = {"n": row["n"], "wall_s": row["wall_s"], "truss_s": round(res.timing["fem_s"] - state["fem"], 5),
                    "cpu_s": round(cpu - state["cpu"], 5), "iterations": res.fem.iterations,
                    "unknowns": res.fem.unknowns, "maxrss_mib": round(_maxrss_mib(), 1)}
            state["fem"], state["cpu"] = res.timing["fem_s"], cpu
            fh.write(json.dumps(line) + "\n")
            fh.flush()

        res = build.run(sc, on_robot=on_robot)
        end = {"end": res.end, "scenario": sc.name, "seed": sc.seed, "robots": len(res.rows),
               "wall_s": round(res.wall_s, 2), "maxrss_mib": round(_maxrss_mib(), 1),
               "loadavg": [round(x, 2) for x in os.getloadavg()], "cpus": os.cpu_count(), "truss": args.truss,
               "metric": res.metric()}
        fh.write(json.dumps(end) + "\n")
    if args.out is not None:
        args.out.mkdir(exist_ok=True)
        output.write(res, args.out)
    print(f"{sc.name} {len(res.rows)} robots seed {sc.seed}: {res.wall_s:.1f} s wall, "
          f"peak memory {end['maxrss_mib']:.0f} MiB, {sc.metric} {res.metric():.1f}; records in {args.record}")
    return 0


def read(path: Path) -> tuple[list[dict], dict | None]:
    """The rows and the end line (None for a run that did not finish) of a record file."""
    opener = gzip.open if path.suffix == ".gz" else open
    with opener(path, "rt") as fh:
        lines = [json.loads(x) for x in fh if x.strip()]
    rows = [x for x in lines if "n" in x]
    end = next((x for x in lines if "end" in x), None)
    return rows, end


def windows(rows: list[dict], width: int, key: str) -> list[tuple[float, float]]:
    """(center n, median of ``key``) over consecutive windows of ``width`` robots."""
    out = []
    for lo in range(0, len(rows) - width + 1, width):
        win = rows[lo:lo + width]
        out.append((statistics.mean(r["n"] for r in win), statistics.median(r[key] for r in win)))
    return out


def plot(args) -> int:
    """Draw the recorded joins' costs against the robots joined."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.2))
    for path in args.plot:
        rows, end = read(path)
        label = path.name.split(".")[0]
        if end is not None:
            label += f" ({end['robots']} robots, {end['wall_s']:.0f} s)"
        elif rows:
            label += f" (stopped at n={rows[-1]['n']})"
        for key, style, what in (("wall_s", "-", "whole join, wall"), ("cpu_s", "-.", "whole join, CPU"),
                                 ("truss_s", "--", "truss, wall")):
            pts = windows(rows, args.window, key)
            if pts:
                ax.plot([p[0] for p in pts], [1e3 * p[1] for p in pts], style, label=f"{label}: {what}")
    ax.set_xlabel("robots in the structure (n)")
    ax.set_ylabel(f"ms per joined robot (median of {args.window})")
    ax.set_yscale("log")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    args.png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.png, dpi=110)
    print(f"wrote {args.png}")
    return 0


def main(argv=None) -> int:
    """The command: ``--record`` a run's joins, or ``--plot`` recorded ones."""
    p = Parser(description=__doc__.splitlines()[0])
    p.add_argument("--robots", type=pos_int, default=1000)
    p.add_argument("--seed", type=nonneg_int, default=7)
    p.add_argument("--scenario", default="tower")
    p.add_argument("--truss", choices=["auto", "cg"], default="auto",
                   help="cg: conjugate gradients at every size, no factor kept across joins")
    p.add_argument("--factor-from", type=int, default=None,
                   help="free tetrahedra from which the factor is kept (default truss_factor.FACTOR_FROM)")
    p.add_argument("--record", type=Path, default=RECORD)
    p.add_argument("--out", type=Path, default=None)
    p.add_argument("--plot", type=Path, nargs="+", default=None, help="record files to plot (no run)")
    p.add_argument("--png", type=Path, default=PNG)
    p.add_argument("--window", type=pos_int, default=50)
    args = p.parse_args(argv)
    if args.robots < 1 or args.window < 1 or (args.factor_from is not None and args.factor_from < 0):
        print("join_cost.py: --robots and --window must be positive, --factor-from >= 0", file=sys.stderr)
        return 2
    try:   # an explicit output path's folder must exist (the defaults' runs/ and docs/ are made)
        if args.record != RECORD:
            check_new_file(str(args.record), "--record")
        if args.out is not None:
            check_new_dir(str(args.out))
        if args.png != PNG:
            check_new_file(str(args.png), "--png", FIGURE_SUFFIXES)
    except ValueError as e:
        print(f"join_cost.py: {e}", file=sys.stderr)
        return 2
    if args.plot:
        missing = [str(x) for x in args.plot if not x.is_file()]
        if missing:
            print(f"join_cost.py: no such record file: {', '.join(missing)}", file=sys.stderr)
            return 2
        for path in args.plot:
            try:
                rows, _ = read(path)
            except (OSError, EOFError, ValueError) as e:   # JSON and UTF-8 errors are ValueErrors
                print(f"join_cost.py: {path}: not a join-cost record file ({' '.join(str(e).split())})",
                      file=sys.stderr)
                return 2
            if not rows or not all("n" in r and "wall_s" in r for r in rows):
                print(f"join_cost.py: {path}: no joins recorded in it (lines with n and wall_s)", file=sys.stderr)
                return 2
        return plot(args)
    return run(args)

