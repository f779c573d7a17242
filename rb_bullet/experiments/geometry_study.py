"""What geometry does to a structure: towers on a plane, a slope and steps; chains from a cliff and an overhang.

    python tools/geometry_study.py run --seeds 10 --robots 20     # the runs -> docs/records/geometry.jsonl.gz
    python tools/geometry_study.py figures                        # records -> docs/figures/geometry_*.png
    python tools/geometry_study.py pictures                       # seed 0 of each case -> docs/figures/geo_*.png

Cases (lengths in sphere radii; the towers start their robots in the same
area, x -14..-4 and y -10..10, on flat ground at z = 0):

* ``tower-plane``: the plane; goal (15, 0, 30).
* ``tower-slope``: ground flat to x = 4, then rising at 15 degrees up +x
  (at the goal's x = 15 the ground is at z = 2.95); goal 30 above that.
* ``tower-steps``: four steps of rise 2 and run 6 up +x from x = 6 (at x =
  15 the ground is at z = 4); goal 30 above that.
* ``chain-ledge``: the built-in ledge (top z = 0, a slab 2 thick ending at x
  = 0 in a cylinder of radius 1, nothing below): the paper's hanging chain;
  goal (2, 0, -60); robots start x -24..-16, y -6..6.
* ``chain-cliff``: a cliff whose top (z = 0) ends at x = 0 in a vertical face
  down to z = -80; goal (2, 0, -60) (the metric: the chain's ``depth``);
  robots start x -24..-16, y -6..6.
* ``chain-overhang``: the same, but the top's last 10 are a lip 4 thick
  jutting over a face set back at x = -10.

Each record: the case, seed, robots, joined, the metric, the height above
the ground under the goal (towers), peak stress, stop reasons, the end, and
the sphere centers (for the figures). ``run`` packs the records with
``rb_bullet.experiments.archive`` (reproducible bytes); ``figures`` reads
them and runs nothing.
"""
from __future__ import annotations

import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from ..cli import Parser, pos_int
from ..core import terrain
from ..core.config import RECORD_BASE
from . import archive

ROOT = Path(".")  # the checkout: its commands run from its root (an installed package is elsewhere)

RECORDS = ROOT / "docs" / "records" / "geometry.jsonl.gz"
FIGURES = ROOT / "docs" / "figures"
GOAL_X = 15.0
TOWER_AREA = [[-14.0, -10.0], [-4.0, 10.0]]
CHAIN_AREA = [[-24.0, -6.0], [-16.0, 6.0]]

#: The readings its records were made under, kept so that the stored records rerun as they were made: the
#: record base (moments in radii with the progress rule, the defaults before 0.3).
MODEL = RECORD_BASE

#: case -> (structure, a mesh maker (or None: the plane; "ledge": the built-in ledge), ground z under a tower's goal)
CASES = {
    "tower-plane": ("tower", None, 0.0),
    "tower-slope": ("tower", lambda: terrain.slope(15.0, half=30.0, flat=4.0), (GOAL_X - 4.0) * np.tan(np.radians(15))),
    "tower-steps": ("tower", lambda: terrain.stairs(steps=4, rise=2.0, run=6.0, width=30.0, start=6.0, back=20.0),
                    4.0),
    "chain-ledge": ("chain", "ledge", 0.0),
    "chain-cliff": ("chain", lambda: terrain.box_union([((-30.0, -15.0, -80.0), (0.0, 15.0, 0.0))]), 0.0),
    "chain-overhang": ("chain", lambda: terrain.overhang(depth=10.0, lip=4.0, width=30.0, back=30.0, drop=80.0), 0.0),
}


def case_scenario(case: str, seed: int, robots: int, mesh: Path | None = None, model: dict | None = None):
    """One case's ``Scenario``, made in Python: its environment (``mesh``, or the built-in one), goal and spawn area.

    ``model``: the readings (default ``MODEL``, those its stored records were made under).
    """
    from ..core.config import parse

    structure, _, ground = CASES[case]
    if structure == "tower":
        goal, area = [GOAL_X, 0.0, round(float(ground) + 30.0, 6)], TOWER_AREA
    else:
        goal, area = [2.0, 0.0, -60.0], CHAIN_AREA
    builtin = "plane" if structure == "tower" else "ledge"
    env = {"kind": "mesh", "path": str(Path(mesh).resolve())} if mesh else {"kind": builtin}
    return parse({"scenario": {"name": case, "structure": structure, "robots": robots, "seed": seed},
                  "environment": env, "goal": {"point": goal}, "spawn": {"area": area},
                  "model": dict(MODEL if model is None else model)}, source=f"<{case}>")


def write_case(folder: Path, case: str, seed: int, robots: int):
    """The case's mesh (if any) written in ``folder``, and its ``Scenario``."""
    make = CASES[case][1]
    mesh = None
    if callable(make):
        mesh = folder / f"{case}.obj"
        if not mesh.exists():
            terrain.write_obj(mesh, *make())
    return case_scenario(case, seed, robots, mesh)


def one_run(case: str, seed: int, robots: int, folder: Path, still: Path | None = None) -> dict:
    """Build one case for one seed in ``folder``; its record (optionally a still of the end)."""
    from ..sim.build import run

    sc = write_case(folder, case, seed, robots)
    on_end = None
    if still is not None:
        on_end = _still_hook(sc, still)
    t0 = time.process_time()
    res = run(sc, on_end=on_end, visual=still is not None)
    s = res.summary()
    spheres = res.structure.spheres.reshape(-1, 3, 3)
    rec = {"run_id": f"{case}-s{seed}", "case": case, "seed": seed, "robots": s["robots"], "joined": s["joined"],
           "metric": sc.metric, "value": s[sc.metric], "peak_stress": s["peak_stress"], "end": s["end"],
           "stop_reasons": s["stop_reasons"], "cpu_s": round(time.process_time() - t0, 1),
           "spheres": np.round(spheres, 3).tolist()}
    if sc.structure == "tower":
        rec["above_ground"] = round(float(s["height"] - CASES[case][2]), 6)
    return rec


def _still_hook(sc, path: Path):
    from ..media.camera import Camera, CameraSpec
    from ..media.frames import snapshot

    def on_end(res, world):
        pts = res.structure.spheres.reshape(-1, 3)
        frame = np.array([[x, y, z] for x in (-14.0, 24.0) for y in (-10.0, 10.0) for z in (0.0,)]) \
            if sc.structure == "tower" else np.array([[x, 0.0, z] for x in (-20.0, 8.0) for z in (2.0, -40.0)])
        tower = sc.structure == "tower"
        spec = CameraSpec(width=800, height=600, follow=False, yaw=np.pi / 2 - (0.45 if tower else 0.1),
                          pitch=-0.35 if tower else -0.12)
        snapshot(world, path, Camera(spec),
                 f"{sc.name}, seed {sc.seed}: {res.structure.n_robots} robots", points=np.vstack([pts, frame]))
    return on_end


def cmd_run(args) -> int:
    """``run``: the cases and seeds not yet recorded, packed into ``RECORDS``."""
    recs = archive.read(RECORDS) if RECORDS.exists() and not args.fresh else []
    done = {r["run_id"] for r in recs}
    with tempfile.TemporaryDirectory() as tmp:
        for seed in range(args.seeds):
            for case in args.cases:
                if f"{case}-s{seed}" in done:
                    continue
                rec = one_run(case, seed, args.robots, Path(tmp))
                recs.append(rec)
                print(f"{rec['run_id']:>20}: joined {rec['joined']}/{rec['robots']}, {rec['metric']} "
                      f"{rec['value']:.2f}, peak stress {rec['peak_stress']:.1f}, {rec['cpu_s']} s cpu", flush=True)
                RECORDS.parent.mkdir(parents=True, exist_ok=True)
                archive.pack(recs, RECORDS)  # after every run: an interrupted study keeps what it did
    print(f"{len(recs)} records in {RECORDS}")
    return 0


def table(recs: list[dict]) -> str:
    """A Markdown table: per case, runs, joined, the metric's median and range, height above ground, peak stress."""
    lines = ["| case | runs (seeds) | joined | metric: median (min-max) | above ground: median | peak stress: median |",
             "|---|---|---|---|---|---|"]
    for case in CASES:
        rs = [r for r in recs if r["case"] == case]
        if not rs:
            continue
        v = [r["value"] for r in rs]
        ag = [r["above_ground"] for r in rs if "above_ground" in r]
        seeds = f"{len(rs)} ({min(r['seed'] for r in rs)}-{max(r['seed'] for r in rs)})"
        joined = f"{sum(r['joined'] for r in rs)}/{sum(r['robots'] for r in rs)}"
        metric = f"{rs[0]['metric']} {statistics.median(v):.2f} ({min(v):.2f}-{max(v):.2f})"
        above = f"{statistics.median(ag):.2f}" if ag else "-"
        stress = f"{statistics.median(r['peak_stress'] for r in rs):.1f}"
        lines.append(f"| {case} | {seeds} | {joined} | {metric} | {above} | {stress} |")
    return "\n".join(lines)


def cmd_figures(args) -> int:
    """``figures``: the study's figures from the records (runs nothing)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    recs = archive.read(RECORDS)
    print(table(recs))
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for ax, kind in zip(axes, ("tower", "chain")):
        cases = [c for c in CASES if c.startswith(kind)]
        key = "above_ground" if kind == "tower" else "value"
        data = [[r[key] for r in recs if r["case"] == c] for c in cases]
        ax.boxplot([d or [np.nan] for d in data], tick_labels=[c.split("-")[1] for c in cases])
        for i, d in enumerate(data):
            ax.plot(np.full(len(d), i + 1) + np.linspace(-0.08, 0.08, len(d)), d, "o", ms=3, alpha=0.6)
        ax.set_ylabel("tower height above the ground under the goal" if kind == "tower" else "chain depth")
        n = max((r["robots"] for r in recs if r["case"].startswith(kind)), default=0)
        lo, hi = min(len(d) for d in data), max(len(d) for d in data)
        ax.set_title(f"{kind}s, {n} robots, {lo if lo == hi else f'{lo}-{hi}'} seeds")
    fig.tight_layout()
    FIGURES.mkdir(parents=True, exist_ok=True)
    out = FIGURES / "geometry_metrics.png"
    fig.savefig(out, dpi=110)
    print(f"wrote {out}")
    out = FIGURES / "geometry_cases.png"
    draw_cases(plt, recs, out)
    print(f"wrote {out}")
    return 0


def draw_cases(plt, recs: list[dict], out: Path, seed: int = 0) -> None:
    """Seed ``seed`` of every case seen from the side (x right, z up), from the records alone.

    The ground's section at y = 0, and the robots' spheres.
    """
    from matplotlib.patches import Circle

    from ..core.mesh import TriMesh

    cases = [c for c in CASES if any(r["case"] == c and r["seed"] == seed for r in recs)]
    fig, axes = plt.subplots(1, len(cases), figsize=(3.2 * len(cases), 4.2))
    for ax, case in zip(np.atleast_1d(axes), cases):
        rec = next(r for r in recs if r["case"] == case and r["seed"] == seed)
        tower = case.startswith("tower")
        xs = np.linspace(-16, 26, 400) if tower else np.linspace(-26, 12, 400)
        zs = np.linspace(-4, 40, 300) if tower else np.linspace(-75, 6, 400)
        make = CASES[case][1]
        if callable(make):
            m = TriMesh(*make())
            X, Z = np.meshgrid(xs, zs)
            inside = m.sdf(np.stack([X, np.zeros_like(X), Z], -1)) < 0
        elif make == "ledge":
            X, Z = np.meshgrid(xs, zs)
            inside = ((X < 0) & (Z < 0) & (Z > -2)) | ((X ** 2 + (Z + 1) ** 2) < 1)
        else:
            X, Z = np.meshgrid(xs, zs)
            inside = Z < 0
        ax.contourf(X, Z, inside.astype(float), levels=[0.5, 1.5], colors=["#b8b8b0"])
        sp = np.asarray(rec["spheres"]).reshape(-1, 3)
        for c in sp[np.argsort(sp[:, 1])]:
            ax.add_patch(Circle((c[0], c[2]), 1.0, fc="#e07020", ec="#703010", lw=0.4, alpha=0.8))
        ax.set_xlim(xs[0], xs[-1])
        ax.set_ylim(zs[0], zs[-1])
        ax.set_aspect("equal")
        ax.set_title(f"{case}\n{rec['metric']} {rec['value']:.1f}, {rec['joined']} robots", fontsize=9)
        ax.tick_params(labelsize=7)
    fig.tight_layout()
    fig.savefig(out, dpi=110)


def cmd_pictures(args) -> int:
    """``pictures``: seed 0 of each case, rendered at its end."""
    FIGURES.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        for case in args.cases:
            path = FIGURES / f"geo_{case}.png"
            rec = one_run(case, 0, args.robots, Path(tmp), still=path)
            print(f"wrote {path} ({rec['joined']} robots)")
    return 0


def main(argv=None) -> int:
    """The command: ``run``, ``figures`` or ``pictures``."""
    ap = Parser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    for name in ("run", "figures", "pictures"):
        p = sub.add_parser(name)
        p.add_argument("--cases", nargs="+", default=list(CASES), choices=list(CASES))
        p.add_argument("--seeds", type=pos_int, default=10)
        p.add_argument("--robots", type=pos_int, default=20)
        p.add_argument("--fresh", action="store_true", help="(run) start the records anew")
    args = ap.parse_args(argv)
    return {"run": cmd_run, "figures": cmd_figures, "pictures": cmd_pictures}[args.cmd](args)

