"""Whole-command benchmarks: a sweep's grid (``sweep``) and commands timed beside a baseline (``runs``)."""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

from .common import children_cpu, section


@section("sweep")
def bench_sweep(args: argparse.Namespace) -> dict:
    """Sweep throughput (runs per minute) of a fixed grid with 1 and with N local worker processes.

    The grid: ``--sweep-runs`` towers of ``--sweep-robots`` robots (F=10,
    B=3, J=5, seeds 0..). Each timing runs the whole grid into a fresh record
    folder on an already warm spawn pool (workers started and PyBullet
    imported beforehand; that start-up is reported apart); median of
    ``--sweep-repeats``. The ratio is throughput with N workers over 1; it
    cannot exceed the free cores of the machine: ``cores used`` (the pool's
    CPU seconds over its wall time) shows how many it got.
    """
    from ...experiments import sweep

    load0 = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    specs = sweep.grid("tower", args.sweep_runs, robots=args.sweep_robots, F=10.0, B=3.0, J=5)
    rows = []
    print(f"{'workers':>7} {'runs':>5} {'median s':>9} {'runs/min':>9} {'startup s':>10} {'cores used':>10}")
    for workers in args.sweep_workers:
        cpu0 = children_cpu()
        t0 = time.perf_counter()
        with sweep.local_executor(workers) as ex:
            pids = {f.result() for f in [ex.submit(sweep.warm_up, 0.5) for _ in range(workers)]}
            startup = time.perf_counter() - t0
            times = []
            for _ in range(args.sweep_repeats):
                with tempfile.TemporaryDirectory() as tmp:
                    t1 = time.perf_counter()
                    rep = sweep.execute(specs, ex, sweep.RecordStore(tmp))
                    times.append(time.perf_counter() - t1)
                    if rep.ran != len(specs) or rep.errors or rep.lost:
                        raise RuntimeError(f"sweep benchmark: {rep}")
        # CPU the pool's processes got over the pool's life (known once they have exited): the cores it used
        cores = (children_cpu() - cpu0) / (time.perf_counter() - t0) if cpu0 is not None else None
        med = statistics.median(times)
        rows.append({"workers": workers, "runs": len(specs), "median_s": med, "times_s": times,
                     "runs_per_min": 60.0 * len(specs) / med, "startup_s": startup, "processes": len(pids),
                     "cores_used": cores})
        print(f"{workers:>7} {len(specs):>5} {med:>9.2f} {60.0 * len(specs) / med:>9.1f} {startup:>10.2f} "
              f"{'-' if cores is None else f'{cores:.2f}':>10}")
    base = next((r for r in rows if r["workers"] == 1), None)
    ratios = {}
    for r in rows:
        if base is not None and r is not base:
            ratios[str(r["workers"])] = r["runs_per_min"] / base["runs_per_min"]
            print(f"{r['workers']} workers / 1: {ratios[str(r['workers'])]:.2f}x (target >= 1.8x on 2 free cores)")
    load1 = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    if load0 is not None:
        print(f"1-minute load average before {load0:.2f}, after {load1:.2f}, on {os.cpu_count()} cpus "
              f"(others' work on the machine lowers the ratio)")
    return {"grid": f"{len(specs)} towers of {args.sweep_robots} robots, F=10 B=3 J=5", "rows": rows,
            "speedup": ratios, "loadavg_before_after": [load0, load1], "cpus": os.cpu_count()}


@section("runs")
def bench_runs(args: argparse.Namespace) -> dict:
    """Whole runs as a user starts them (``python -m rb_bullet.scenario ...``, start-up included).

    Each command runs ``--run-repeats`` times; with ``--baseline DIR`` (a
    checkout of other code) the same command runs on that code in turn, A B A
    B ..., so that a drift in the machine's speed falls on both, and the
    ratios new / baseline are taken pair by pair. Wall and CPU seconds of the
    child process; medians. Each pair's ``structure.json`` is compared byte
    for byte.
    """
    import resource
    import subprocess

    cmds = [["tower", "--robots", "1"]] + [["tower", "--robots", str(args.run_robots), "--seed", str(s)]
                                           for s in range(args.tower_repeats)]
    codes = {"new": None} if args.baseline is None else {"new": None, "baseline": str(args.baseline)}
    out: dict = {}
    with tempfile.TemporaryDirectory() as tmp:
        for cmd in cmds:
            key = " ".join(cmd)
            times: dict = {c: {"wall": [], "cpu": []} for c in codes}
            same = []
            for r in range(args.run_repeats):
                files = {}
                for code, path in codes.items():
                    env = dict(os.environ)
                    if path is not None:
                        env["PYTHONPATH"] = path + os.pathsep + env.get("PYTHONPATH", "")
                    dest = Path(tmp) / f"{code}-{r}"
                    before = resource.getrusage(resource.RUSAGE_CHILDREN)
                    t0 = time.perf_counter()
                    subprocess.run([sys.executable, "-m", "rb_bullet.scenario", *cmd, "--out", str(dest)], env=env,
                                   cwd=tmp, check=True, capture_output=True)
                    times[code]["wall"].append(time.perf_counter() - t0)
                    after = resource.getrusage(resource.RUSAGE_CHILDREN)
                    times[code]["cpu"].append(after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime)
                    files[code] = (dest / "structure.json").read_bytes()
                same.append(len(set(files.values())) == 1)
            row = {c: {k: statistics.median(v) for k, v in t.items()} for c, t in times.items()}
            line = f"{key}: wall {row['new']['wall']:.2f} s, cpu {row['new']['cpu']:.2f} s"
            if "baseline" in codes:
                for k in ("wall", "cpu"):
                    row[f"{k}_ratio"] = statistics.median(a / b for a, b in zip(times["new"][k], times["baseline"][k]))
                row["identical"] = all(same)
                line += (f"; baseline wall {row['baseline']['wall']:.2f} s, cpu {row['baseline']['cpu']:.2f} s; "
                         f"new / baseline: wall {row['wall_ratio']:.3f}, cpu {row['cpu_ratio']:.3f}; "
                         f"structure.json {'identical' if row['identical'] else 'DIFFERS'}")
            print(line, flush=True)
            out[key] = {"times": times, **row}
    return out
