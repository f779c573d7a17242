"""Soak test: many consecutive seeds of every bundled scenario, through the command line.

    python tools/soak.py                        # 20 seeds of each scenario, default robots (long)
    python tools/soak.py --seeds 3 --robots 10  # a quick check
    python tools/soak.py --scenarios tower bridge --jobs 2 --json soak.json
    python tools/soak.py --seeds 20 --robots 5 --robots-max 20 --interrupt 0.6 --media 0.3 --jobs 2
    python tools/soak.py --seeds 15 --robots 3 --robots-max 12 --interrupt 0.5 --media 0.2 --bonds 0.4 --active 0.4

Each run is ``python -m rb_bullet.scenario NAME --seed S --out TMP --quiet``
in its own process and session (a crash in Bullet cannot take the soak down
with it, and what the run leaves running is found). With ``--interrupt P``
a run is, with probability P, sent SIGINT, SIGTERM or SIGKILL (``--signals``)
at a random moment of its first ``--interrupt-max`` seconds, start-up
included; with ``--media P`` it also records a video and a still; with
``--bonds P`` it gets a ``--bond-strength`` (log-uniform in 1e-3..1e3
weights: from bonds that hold nothing, every robot lost, to bonds that
hold everything); with ``--active P`` it climbs 2 to 4 robots at once
(``--active K``, with a bond strength too).
Besides the bundled scenarios (their meshes and spawn areas: ``stairs``,
``boulders``) the mix holds ``sheet``: an open terrain
sheet (a 2-triangle mesh, normals up) whose spawn area reaches 15 past its
edge, written into the run's folder. The soak's own choices (robots,
signals, moments, bond strengths, K) come from ``--soak-seed``.

A run's problems are tallied: ``crash`` (an exit status the run's fate does
not explain, a traceback, the per-run timeout), ``half`` (a file under a
final name that does not read whole, a set without its summary that claims
robots, a temporary file left by a run that was not SIGKILLed, a video that
does not play, an interrupted summary not marked so), ``stray`` (a process of
the run's session alive 3 s after it ended), ``nan`` (a NaN or inf in
summary.json, growth.csv or structure.json), ``lost`` (robots unaccounted for:
the stop reasons, growth rows, joined robots and structure robots disagree
with the robots added), ``unknown`` (a stop reason outside
``sim.climber.STOP_REASONS``). Prints a table per scenario (problems, stop
reasons, signals, wall time) and exits 1 on any problem, 0 otherwise.
"""
from __future__ import annotations

import csv
import io
import json
import math
import os
import random
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from collections import Counter
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import rb_bullet

from ..cli import Parser, die, finite_float, nonneg_int, pos_int
from ..core.atomic import atomic_write
from ..core.config import registry
from ..sim.climber import STOP_REASONS

#: The runs in progress (each in its own session: a Ctrl-C to the soak is passed on to them).
LIVE: set = set()
PROBLEMS = ("crash", "half", "stray", "nan", "lost", "unknown")
SIGNALS = {"INT": signal.SIGINT, "TERM": signal.SIGTERM, "KILL": signal.SIGKILL}
FINAL = ("summary.json", "growth.csv", "structure.json")
#: Scenarios of the soak's own, written into each run's folder: name -> {file: text}, the TOML as "s.toml".
SYNTHETIC = {"sheet": {
    "sheet.obj": "v -10 -10 0\nv 10 -10 0\nv 10 10 0\nv -10 10 0\nf 1 2 3\nf 1 3 4\n",
    "s.toml": '[scenario]\nname = "sheet"\nstructure = "tower"\nrobots = 10\n[environment]\nkind = "mesh"\n'
              'path = "sheet.obj"\n[goal]\npoint = [0.0, 0.0, 12.0]\n[spawn]\narea = [[5.0, -5.0], [25.0, 5.0]]\n',
}}
#: The package's folder on the children's path, so a checkout soaks as well as an installed package.
ENV = dict(os.environ, PYTHONPATH=os.pathsep.join([str(Path(rb_bullet.__file__).resolve().parent.parent),
                                                   os.environ.get("PYTHONPATH", "")]))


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
    lost = s.get("robots_lost") or 0  # with a bond strength, robots lost when bonds broke
    if not (n == len(rows) == sum(s.get("stop_reasons", {}).values())
            and s.get("joined") == len(st.get("robots", [])) == n - lost
            and Counter(r["stop_reason"] for r in rows) == Counter(s.get("stop_reasons", {}))):
        problems.append("lost")
    if not {r["stop_reason"] for r in rows} <= set(STOP_REASONS):
        problems.append("unknown")
    return s, problems


def whole(out: Path, killed: bool) -> list[str]:
    """What is half-written in a run's folder (empty: nothing); ``killed``: the run got SIGKILL."""
    problems = []
    names = {p.name for p in out.iterdir()} if out.is_dir() else set()
    for name in sorted(set(FINAL) & names):
        try:
            text = (out / name).read_text()
            json.loads(text) if name.endswith(".json") else list(csv.DictReader(io.StringIO(text)))
        except (OSError, ValueError) as e:
            problems.append(f"half: {name} does not read whole ({e})")
    if "summary.json" not in names and "growth.csv" in names and not killed:
        # only a SIGKILL between the files may leave a set without its summary (written last)
        problems.append("half: growth.csv without summary.json")
    temps = sorted(n for n in names if n.startswith("."))
    if temps and not killed:
        problems.append(f"half: temporary files left: {', '.join(temps)}")
    return problems


def _media_problems(tmp: Path, killed: bool) -> list[str]:
    problems = []
    names = {p.name for p in tmp.iterdir()}
    if "v.mp4" in names:
        from ..media.video import probe_video

        try:
            if probe_video(tmp / "v.mp4")["frames"] < 1:
                problems.append("half: v.mp4 has no frames")
        except Exception as e:  # noqa: BLE001 - whatever ffmpeg says, the video does not play
            problems.append(f"half: v.mp4 does not play ({' '.join(str(e).split())[:80]})")
    if "s.png" in names:
        data = (tmp / "s.png").read_bytes()
        if not data.startswith(b"\x89PNG") or not data.rstrip().endswith(b"IEND\xaeB`\x82"):
            problems.append("half: s.png is not a whole PNG")
    temps = sorted(n for n in names if n.startswith(".v.mp4") or n.startswith(".s.png"))
    if temps and not killed:
        problems.append(f"half: temporary media left: {', '.join(temps)}")
    return problems


def _session(sid: int) -> list[int]:
    """The live processes of session ``sid``."""
    pids = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                stat = Path(f"/proc/{d}/stat").read_text()
            except OSError:
                continue
            fields = stat[stat.rindex(")") + 2:].split()
            if fields[0] != "Z" and int(fields[3]) == sid:
                pids.append(int(d))
    return pids


def _strays(sid: int, wait_s: float = 3.0) -> list[int]:
    """Processes of the run's session still alive ``wait_s`` after it ended (then killed)."""
    t0 = time.monotonic()
    while (left := _session(sid)) and time.monotonic() - t0 < wait_s:
        time.sleep(0.05)
    for pid in left:
        try:
            os.kill(pid, signal.SIGKILL)
        except OSError:
            pass
    return left


def _before_any_code(err: str) -> bool:
    """Whether a KeyboardInterrupt traceback lies wholly in the interpreter's own start-up.

    A SIGINT in the first milliseconds, while Python itself starts (``site``,
    ``runpy``, their frozen modules), comes before any file of the package
    runs, so no handler of the package can be in place yet.
    """
    files = [ln.split('"')[1] for ln in err.splitlines() if ln.strip().startswith('File "')]
    return err.strip().endswith("KeyboardInterrupt") and bool(files) and all(f.startswith("<frozen ") for f in files)


def run_one(name: str, seed: int, robots: int | None, timeout: float, sig: int | None = None,
            delay: float = 0.0, media: bool = False, bonds: float | None = None, active: int | None = None) -> dict:
    """One run in a subprocess (signalled ``sig`` after ``delay`` s); a record of what it did and what went wrong.

    ``bonds``: its ``--bond-strength`` (weights), ``active``: its ``--active`` (None: not given).
    """
    fate = {None: "none", signal.SIGINT: "INT", signal.SIGTERM: "TERM", signal.SIGKILL: "KILL"}[sig]
    rec = {"scenario": name, "seed": seed, "signal": fate, "media": media, "problems": [], "robots": 0,
           "stop_reasons": {}, "bonds": bonds, "active": active}
    with tempfile.TemporaryDirectory(prefix=f"soak-{name}-{seed}-") as tmp:
        tmp = Path(tmp)
        out = tmp / "run"
        for fname, text in SYNTHETIC.get(name, {}).items():
            (tmp / fname).write_text(text)
        which = ["--scenario-file", str(tmp / "s.toml")] if name in SYNTHETIC else [name]
        cmd = [sys.executable, "-m", "rb_bullet.scenario", *which, "--seed", str(seed), "--out", str(out), "--quiet"]
        if robots is not None:
            cmd += ["--robots", str(robots)]
        if bonds is not None:
            cmd += ["--bond-strength", f"{bonds:.6g}"]
        if active is not None:
            cmd += ["--active", str(active)]
        if media:
            cmd += ["--video", str(tmp / "v.mp4"), "--snapshot", str(tmp / "s.png")]
        t0 = time.perf_counter()
        p = subprocess.Popen(cmd, cwd=tmp, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                             start_new_session=True)
        LIVE.add(p)
        try:
            if sig is not None:
                try:
                    p.communicate(timeout=delay)
                    fate = rec["signal"] = "late"  # it ended before the signal was due
                except subprocess.TimeoutExpired:
                    p.send_signal(sig)
            _, err = p.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            p.kill()
            p.communicate()
            rec["problems"].append(f"crash: timeout after {timeout:g} s")
            err = ""
        finally:
            LIVE.discard(p)
        rec["wall_s"] = time.perf_counter() - t0
        strays = _strays(p.pid)
        if strays:
            rec["problems"].append(f"stray: {len(strays)} process(es) left: {strays}")
        if rec["problems"]:
            return rec
        # a signal before the command's handlers are in place (the interpreter starting) ends it by the signal
        expected = {"none": {0}, "late": {0}, "INT": {0, 130, -signal.SIGINT}, "TERM": {0, 143, -signal.SIGTERM},
                    "KILL": {0, -signal.SIGKILL}}[fate]
        if fate == "INT" and _before_any_code(err):
            rec["prestart"] = True  # counted apart: no code of the package had run yet
            rec["code"] = p.returncode
            return rec
        if p.returncode not in expected or "Traceback" in err:
            last = (err.strip().splitlines() or ["(no stderr)"])[-1]
            rec["problems"].append(f"crash: exit {p.returncode} after signal {fate}: {last}")
            return rec
        killed = fate == "KILL"
        rec["problems"] += whole(out, killed)
        if media:
            rec["problems"] += _media_problems(tmp, killed)
        if p.returncode == 0 and media and not {"v.mp4", "s.png"} <= {q.name for q in tmp.iterdir()}:
            rec["problems"].append("half: a finished run without its video or still")
        if (out / "summary.json").exists() and not rec["problems"]:
            s, problems = check(out)
            rec["problems"] += problems
            if p.returncode in (130, 143) and not (s.get("interrupted") and s.get("end") == "interrupted"):
                rec["problems"].append("half: an interrupted run's summary is not marked interrupted")
            rec.update({"robots": s.get("robots", 0), "stop_reasons": s.get("stop_reasons", {}),
                        "metric": s.get(_metric_key(s)), "crossed": s.get("crossed"),
                        "lost": s.get("robots_lost") or 0})
        elif p.returncode == 0 and not rec["problems"]:
            rec["problems"].append("crash: exit 0 without summary.json")
    rec["code"] = p.returncode
    return rec


def _metric_key(s: dict) -> str:
    return next((k for k in ("height", "depth", "reach") if k in s), "height")


def table(records: list[dict], names: list[str]) -> str:
    """The Markdown table of a soak: per scenario, runs, ends, stop reasons and fates."""
    reasons = [r for r in STOP_REASONS if any(r in x["stop_reasons"] for x in records)]
    fates = [f for f in ("INT", "TERM", "KILL", "late") if any(x.get("signal") == f for x in records)]
    head = ["scenario", "runs", *PROBLEMS, "robots", *reasons, *(f"sig {f}" for f in fates), "wall med s",
            "wall max s"]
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
        sigs = Counter(r.get("signal") for r in rs)
        lines.append([name, len(rs), *(kinds.get(k, 0) for k in PROBLEMS), sum(r["robots"] for r in rs),
                      *(stops.get(k, 0) for k in reasons), *(sigs.get(f, 0) for f in fates),
                      f"{statistics.median(walls):.1f}", f"{max(walls):.1f}"])
    rows = [head] + [[str(c) for c in ln] for ln in lines]
    widths = [max(len(r[i]) for r in rows) for i in range(len(head))]
    return "\n".join("  ".join(c.rjust(w) if i else c.ljust(w) for i, (c, w) in enumerate(zip(r, widths)))
                     for r in rows)


def main(argv=None) -> int:
    """The command: run every scenario over its seeds, check each run's output, report."""
    ap = Parser(prog="python tools/soak.py", description="Soak every scenario over consecutive seeds.")
    ap.add_argument("--seeds", type=pos_int, default=20, help="consecutive seeds per scenario (default 20)")
    ap.add_argument("--first-seed", type=nonneg_int, default=0, help="the first seed (default 0)")
    ap.add_argument("--robots", type=pos_int, help="robots per run (default: each scenario's own)")
    ap.add_argument("--scenarios", nargs="+", metavar="NAME", help="scenarios to soak (default: all bundled)")
    ap.add_argument("--jobs", type=pos_int, default=1, help="runs at once (default 1)")
    ap.add_argument("--timeout", type=pos_int, default=3600, help="seconds before a run counts as a crash")
    ap.add_argument("--json", metavar="PATH", help="also write every run's record as JSON")
    ap.add_argument("--robots-max", type=pos_int, help="draw each run's robots from --robots .. this")
    ap.add_argument("--interrupt", type=finite_float, default=0.0, metavar="P",
                    help="probability that a run is sent a signal (default 0)")
    ap.add_argument("--signals", default="INT,TERM,KILL", help="signals to draw from (default INT,TERM,KILL)")
    ap.add_argument("--interrupt-max", type=finite_float, default=3.0, metavar="S",
                    help="a signal comes within the run's first S seconds (default 3)")
    ap.add_argument("--media", type=finite_float, default=0.0, metavar="P",
                    help="probability that a run also records a video and a still (default 0)")
    ap.add_argument("--bonds", type=finite_float, default=0.0, metavar="P",
                    help="probability that a run gets a --bond-strength in 1e-3..1e3 (default 0)")
    ap.add_argument("--active", type=finite_float, default=0.0, metavar="P",
                    help="probability that a run climbs 2 to 4 robots at once, --active K (default 0)")
    ap.add_argument("--soak-seed", type=nonneg_int, default=0, help="seed of the soak's own choices (default 0)")
    args = ap.parse_args(argv)
    sigs = [s.strip().upper().removeprefix("SIG") for s in args.signals.split(",")]
    if any(s not in SIGNALS for s in sigs):
        die(f"--signals: choose from {', '.join(SIGNALS)}, got {args.signals}")
    for flag, v in (("--interrupt", args.interrupt), ("--media", args.media), ("--bonds", args.bonds),
                    ("--active", args.active)):
        if not 0.0 <= v <= 1.0:
            die(f"{flag} must be a probability in [0, 1], got {v:g}")
    if args.interrupt_max <= 0:
        die(f"--interrupt-max must be > 0, got {args.interrupt_max:g}")
    if args.robots_max is not None and (args.robots is None or args.robots_max < args.robots):
        die("--robots-max needs --robots, and at least as many")
    reg = registry()
    names = args.scenarios or [*reg, *SYNTHETIC]
    bad = [n for n in names if n not in reg and n not in SYNTHETIC]
    if bad:
        die(f"unknown scenario {bad[0]!r}; choose from {', '.join([*reg, *SYNTHETIC])}")
    if args.json and not Path(args.json).resolve().parent.is_dir():
        die(f"--json {args.json}: parent folder does not exist")
    rng = random.Random(args.soak_seed)
    jobs = []
    for s in range(args.first_seed, args.first_seed + args.seeds):
        for n in names:
            robots = args.robots if args.robots_max is None else rng.randint(args.robots, args.robots_max)
            sig = SIGNALS[rng.choice(sigs)] if rng.random() < args.interrupt else None
            delay = rng.uniform(0.0, args.interrupt_max)
            media = rng.random() < args.media
            bonds = 10.0 ** rng.uniform(-3.0, 3.0) if rng.random() < args.bonds else None
            active = rng.randint(2, 4) if rng.random() < args.active else None
            jobs.append((n, s, robots, sig, delay, media, bonds, active))
    records: list[dict] = []
    t0 = time.perf_counter()
    interrupted = False
    pool = ThreadPoolExecutor(max_workers=args.jobs)
    try:
        futures = [pool.submit(run_one, n, s, robots, args.timeout, sig, delay, media, bonds, active)
                   for n, s, robots, sig, delay, media, bonds, active in jobs]
        for i, f in enumerate(futures, 1):
            r = f.result()
            records.append(r)
            flag = "; ".join(r["problems"]) or ("ok (SIGINT during Python's own start-up)" if r.get("prestart")
                                                 else "ok")
            print(f"[{i}/{len(jobs)}] {r['scenario']} seed {r['seed']}: {r['robots']} robots, "
                  f"signal {r['signal']}, exit {r.get('code')}, {r['wall_s']:.1f} s, {flag}", file=sys.stderr,
                  flush=True)
    except KeyboardInterrupt:
        # the runs are in sessions of their own: pass the Ctrl-C on, and start no more
        interrupted = True
        pool.shutdown(wait=False, cancel_futures=True)
        for q in list(LIVE):
            q.send_signal(signal.SIGINT)
        print("interrupted: the table covers the runs finished", file=sys.stderr)
    else:
        pool.shutdown()
    print(table(records, names))
    problems = [(r["scenario"], r["seed"], p) for r in records for p in r["problems"]]
    for name, seed, p in problems:
        print(f"problem: {name} seed {seed}: {p}")
    early = [r for r in records if r.get("prestart")]
    for r in early:
        print(f"note: {r['scenario']} seed {r['seed']}: the SIGINT came while the interpreter itself started "
              f"(a KeyboardInterrupt in Python's start-up, before any file of the package ran)")
    sent = Counter(r["signal"] for r in records if r["signal"] not in ("none", "late"))
    print(f"signals that came mid-run: {dict(sorted(sent.items()))}; runs with a video and a still: "
          f"{sum(r['media'] for r in records)}, with a bond strength: "
          f"{sum(r['bonds'] is not None for r in records)}, with --active: "
          f"{sum(r['active'] is not None for r in records)}; robots lost: "
          f"{sum(r.get('lost', 0) for r in records)}")
    print(f"{len(records)} runs, {len(problems)} problems, {len(early)} interrupted before any package code, "
          f"{time.perf_counter() - t0:.1f} s")
    if args.json:
        atomic_write(Path(args.json), json.dumps({"robots": args.robots, "records": records}, indent=1) + "\n")
    if interrupted:
        return 130
    return 1 if problems else 0

