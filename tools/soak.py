"""Soak test: many consecutive seeds of every bundled scenario, through the command line.

    python tools/soak.py                        # 20 seeds of each scenario, default robots (long)
    python tools/soak.py --seeds 3 --robots 10  # a quick check
    python tools/soak.py --scenarios tower bridge --jobs 2 --json soak.json

Each run is ``python -m rb_bullet.scenario NAME --seed S --out TMP --quiet``
in its own process (a crash in Bullet cannot take the soak down with it). A
run's problems are tallied: ``crash`` (non-zero exit, a traceback, a missing
or unreadable file, or the per-run timeout), ``nan`` (a NaN or inf in
summary.json, growth.csv or structure.json), ``lost`` (robots unaccounted for:
the stop reasons, growth rows, joined robots and structure robots disagree
with the robots added), ``unknown`` (a stop reason outside
``sim.climber.STOP_REASONS``). Prints a table per scenario (problems, stop reasons,
wall time) and exits 1 on any problem, 0 otherwise.
"""
from __future__ import annotations

import csv
import io
import json
import math
import statistics
import subprocess
import sys
import tempfile
import time
from collections import Counter
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from rb_bullet.cli import Parser, die, nonneg_int, pos_int
from rb_bullet.core.atomic import atomic_write
from rb_bullet.core.config import registry
from rb_bullet.sim.climber import STOP_REASONS

PROBLEMS = ("crash", "nan", "lost", "unknown")


def _finite(obj) -> bool:
    if isinstance(obj, dict):
        return all(_finite(v) for v in obj.values())
    if isinstance(obj, list):
        return all(_finite(v) for v in obj)
    return not isinstance(obj, float) or math.isfinite(obj)


def _nonfinite(name):
    raise ValueError(name)


def check(out: Path) -> tuple[dict, list[str]]:
    """Read a run's files; returns (summary, problems)."""
    problems = []
    try:
        s = json.loads((out / "summary.json").read_text())
        rows = list(csv.DictReader(io.StringIO((out / "growth.csv").read_text())))
        st = json.loads((out / "structure.json").read_text())
    except (OSError, ValueError) as e:
        return {}, [f"crash: unreadable output ({e})"]
    strict = True
    for f in ("summary.json", "structure.json"):
        try:
            json.loads((out / f).read_text(), parse_constant=_nonfinite)
        except ValueError:
            strict = False
    cells_ok = all(math.isfinite(float(v)) for r in rows for k, v in r.items() if k != "stop_reason")
    if not (strict and _finite(s) and _finite(st) and cells_ok):
        problems.append("nan")
    n = s.get("robots")
    if not (n == len(rows) == sum(s.get("stop_reasons", {}).values()) == s.get("joined") == len(st.get("robots", []))
            and Counter(r["stop_reason"] for r in rows) == Counter(s.get("stop_reasons", {}))):
        problems.append("lost")
    if not {r["stop_reason"] for r in rows} <= set(STOP_REASONS):
        problems.append("unknown")
    return s, problems


def run_one(name: str, seed: int, robots: int | None, timeout: float) -> dict:
    """One run in a subprocess; a record of what it did and what went wrong."""
    with tempfile.TemporaryDirectory(prefix=f"soak-{name}-{seed}-") as tmp:
        out = Path(tmp) / "run"
        cmd = [sys.executable, "-m", "rb_bullet.scenario", name, "--seed", str(seed), "--out", str(out), "--quiet"]
        if robots is not None:
            cmd += ["--robots", str(robots)]
        t0 = time.perf_counter()
        try:
            p = subprocess.run(cmd, cwd=tmp, capture_output=True, text=True, timeout=timeout)
        except subprocess.TimeoutExpired:
            return {"scenario": name, "seed": seed, "problems": [f"crash: timeout after {timeout:g} s"],
                    "wall_s": time.perf_counter() - t0, "robots": 0, "stop_reasons": {}}
        wall = time.perf_counter() - t0
        if p.returncode != 0 or "Traceback" in p.stderr:
            last = (p.stderr.strip().splitlines() or ["(no stderr)"])[-1]
            return {"scenario": name, "seed": seed, "problems": [f"crash: exit {p.returncode}: {last}"],
                    "wall_s": wall, "robots": 0, "stop_reasons": {}}
        s, problems = check(out)
    return {"scenario": name, "seed": seed, "problems": problems, "wall_s": wall, "robots": s.get("robots", 0),
            "stop_reasons": s.get("stop_reasons", {}), "metric": s.get(_metric_key(s)), "crossed": s.get("crossed")}


def _metric_key(s: dict) -> str:
    return next((k for k in ("height", "depth", "reach") if k in s), "height")


def table(records: list[dict], names: list[str]) -> str:
    reasons = [r for r in STOP_REASONS if any(r in x["stop_reasons"] for x in records)]
    head = ["scenario", "runs", *PROBLEMS, "robots", *reasons, "wall med s", "wall max s"]
    lines = []
    for name in names:
        rs = [r for r in records if r["scenario"] == name]
        if not rs:
            continue
        kinds = Counter(p.split(":")[0] for r in rs for p in r["problems"])
        stops = Counter()
        for r in rs:
            stops.update(r["stop_reasons"])
        walls = [r["wall_s"] for r in rs]
        lines.append([name, len(rs), *(kinds.get(k, 0) for k in PROBLEMS), sum(r["robots"] for r in rs),
                      *(stops.get(k, 0) for k in reasons), f"{statistics.median(walls):.1f}", f"{max(walls):.1f}"])
    rows = [head] + [[str(c) for c in ln] for ln in lines]
    widths = [max(len(r[i]) for r in rows) for i in range(len(head))]
    return "\n".join("  ".join(c.rjust(w) if i else c.ljust(w) for i, (c, w) in enumerate(zip(r, widths)))
                     for r in rows)


def main(argv=None) -> int:
    ap = Parser(prog="python tools/soak.py", description="Soak every scenario over consecutive seeds.")
    ap.add_argument("--seeds", type=pos_int, default=20, help="consecutive seeds per scenario (default 20)")
    ap.add_argument("--first-seed", type=nonneg_int, default=0, help="the first seed (default 0)")
    ap.add_argument("--robots", type=pos_int, help="robots per run (default: each scenario's own)")
    ap.add_argument("--scenarios", nargs="+", metavar="NAME", help="scenarios to soak (default: all bundled)")
    ap.add_argument("--jobs", type=pos_int, default=1, help="runs at once (default 1)")
    ap.add_argument("--timeout", type=pos_int, default=3600, help="seconds before a run counts as a crash")
    ap.add_argument("--json", metavar="PATH", help="also write every run's record as JSON")
    args = ap.parse_args(argv)
    reg = registry()
    names = args.scenarios or list(reg)
    bad = [n for n in names if n not in reg]
    if bad:
        die(f"unknown scenario {bad[0]!r}; choose from {', '.join(reg)}")
    if args.json and not Path(args.json).resolve().parent.is_dir():
        die(f"--json {args.json}: parent folder does not exist")
    jobs = [(n, s) for n in names for s in range(args.first_seed, args.first_seed + args.seeds)]
    records: list[dict] = []
    t0 = time.perf_counter()
    interrupted = False
    pool = ThreadPoolExecutor(max_workers=args.jobs)
    try:
        futures = [pool.submit(run_one, n, s, args.robots, args.timeout) for n, s in jobs]
        for i, f in enumerate(futures, 1):
            r = f.result()
            records.append(r)
            flag = "; ".join(r["problems"]) or "ok"
            print(f"[{i}/{len(jobs)}] {r['scenario']} seed {r['seed']}: {r['robots']} robots, "
                  f"{r['wall_s']:.1f} s, {flag}", file=sys.stderr, flush=True)
    except KeyboardInterrupt:
        # the runs themselves got the Ctrl-C too (same process group) and stop; start no more
        interrupted = True
        pool.shutdown(wait=False, cancel_futures=True)
        print("interrupted: the table covers the runs finished", file=sys.stderr)
    else:
        pool.shutdown()
    print(table(records, names))
    problems = [(r["scenario"], r["seed"], p) for r in records for p in r["problems"]]
    for name, seed, p in problems:
        print(f"problem: {name} seed {seed}: {p}")
    print(f"{len(records)} runs, {len(problems)} problems, {time.perf_counter() - t0:.1f} s")
    if args.json:
        atomic_write(Path(args.json), json.dumps({"robots": args.robots, "records": records}, indent=1) + "\n")
    if interrupted:
        return 130
    return 1 if problems else 0


if __name__ == "__main__":
    raise SystemExit(main())
