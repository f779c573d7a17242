"""How each robot's structure conforms to uneven ground: FireAnt3D and the lattice module, towers on a mesh.

    python tools/uneven_study.py run --seeds 10       # the runs -> docs/records/robots-uneven.jsonl.gz
    python tools/uneven_study.py measure              # the footprint measures again, from the stored bodies
    python tools/uneven_study.py figures              # records -> docs/figures/uneven_*.png (runs nothing)

The paper argues that amorphous structures "can also better conform to
arbitrary environments" (section 1). Cases (lengths in sphere radii; the
scenario's F, B and J, 10, 3 and 5, and its model readings):

* ``boulders``: the bundled boulders scenario (``scenarios/boulders.toml``:
  twelve rounded rocks up to 3.9 high on a floor at z = 0); goal (0, 0, 16);
  robots start in the area x -23..-18, y -20..20.
* ``plane``: the same goal and area on the plane z = 0 (the control: what
  each robot does where there is nothing to conform to).
* ``stairs``: the bundled stairs scenario (four steps of rise 2 and run 6;
  goal 10 above the top landing, at z = 18).

The robots: FireAnt3D (``fireant3d``), the lattice module with its default
environment cells (``cube``: a cell is the environment's when the solid
overlaps it) and with the nearest voxelization (``cube-center``: when it
holds the cell's center), ``VARIANTS``.

Each run adds robots one at a time (the paper's protocol) up to ``BUDGET``
and stops once ``MEASURE_AT`` robots have joined and the tower has reached
the goal's height (its highest body center at or above the goal's z).
Measured on the structure of the first ``MEASURE_AT`` robots (the same count
for both robots):

* ``env_bonds``: robot-environment bonds (FireAnt3D: its structure's bonds
  to the environment; the cube: its face bonds to environment cells) and
  ``env_bodies``: how many robots have one.
* Under the structure, on a grid of ``GRID`` (columns in its footprint):
  the underside (the lowest point of the bodies over each column: a
  sphere's lower cap, radius 1; a module's bottom face, half its edge below
  its center) and the ground (the environment's top surface there). The
  footprint is the columns where the underside lies less than ``FOOT`` above
  the ground (the base, not an overhang higher up; ``FOOT`` exceeds the
  deepest gap under a module resting on an environment cell, one edge);
  ``footprint`` its area, ``contact_share`` its share within ``CONTACT`` of
  the ground (or below it), ``clearance`` the mean gap over it (negative
  where a body enters the ground), ``inside_share`` its share more than
  ``CONTACT`` inside the ground and ``depth`` the mean depth inside (0 where
  outside).
* ``robots_to_goal``: the first robot count at which the tower reached the
  goal's height (None within ``BUDGET``), and the height after each robot.

``run`` packs the records with ``rb_bullet.experiments.archive`` after every
run (an interrupted study keeps what it did); ``figures`` reads them.
"""
from __future__ import annotations

import dataclasses
import statistics
import time
from collections import Counter
from pathlib import Path

import numpy as np

from ..cli import Parser, nonneg_int, pos_int
from ..core import cube
from ..core.envspec import EnvSpec
from ..core.lattice_mesh import ground_under, underside
from . import archive

ROOT = Path(".")  # the checkout: its commands run from its root (an installed package is elsewhere)

RECORDS = ROOT / "docs" / "records" / "robots-uneven.jsonl.gz"
FIGURES = ROOT / "docs" / "figures"
#: case -> (the bundled scenario file, whether its environment is replaced by the plane z = 0)
CASES = {"plane": ("boulders.toml", True), "boulders": ("boulders.toml", False), "stairs": ("stairs.toml", False)}
#: robot variant -> (robot kind, the lattice's env rule): the cube's default rule ``overlap`` (a cell is the
#: environment's when the solid overlaps it: modules never enter the ground) and ``center`` (when it holds the
#: cell's center: a module may sink into the ground by up to half an edge), ``core.lattice.ENV_RULES``
VARIANTS = {"fireant3d": ("fireant3d", None), "cube": ("cube", "overlap"), "cube-center": ("cube", "center")}
ROBOT_KINDS = tuple(VARIANTS)
#: At most this many robots per run.
BUDGET = 100
#: The structure is measured after this many robots have joined.
MEASURE_AT = 30
#: The columns' spacing under a structure, in sphere radii.
GRID = 0.1
#: The footprint: columns whose underside lies less than this above the ground, in sphere radii.
FOOT = 3.0
#: The side view draws the bodies within this of the median y, in sphere radii.
BAND = 4.0
#: A column is in contact when its underside lies within this of the ground, in sphere radii.
CONTACT = 0.2


def case_scenario(case: str, robot: str, seed: int, robots: int = BUDGET):
    """One case's ``Scenario`` for one robot and seed: the bundled scenario file, its budget ``robots``."""
    from ..core.config import load
    from ..core.robot import scenarios_dir

    name, flat = CASES[case]
    sc = load(scenarios_dir() / name)   # the bundled file, from a checkout or an install
    sc = dataclasses.replace(sc, robots=robots, seed=seed, robot=VARIANTS[robot][0])
    return dataclasses.replace(sc, environment=EnvSpec(), name="plane") if flat else sc


def conformance(env, kind: str, bodies: np.ndarray) -> dict:
    """The footprint measures of a structure's bodies (module centers or sphere centers, (m, 3)) over ``env``.

    Args:
        env: the environment (``core.env.Environment``: a plane or meshes).
        kind: ``"cube"`` (modules of edge ``cube.EDGE``) or ``"sphere"`` (spheres of radius 1).
        bodies: (m, 3) the body centers, in sphere radii.

    Returns:
        ``footprint`` (area, sphere radii squared), ``contact_share`` (0-1), ``clearance`` (mean, sphere
        radii), ``inside_share`` (0-1) and ``depth`` (mean, sphere radii), as the module docstring defines them.
    """
    half = 0.5 * cube.EDGE if kind == "cube" else 1.0
    b = np.asarray(bodies, dtype=float).reshape(-1, 3)
    lo, hi = b[:, :2].min(axis=0) - half, b[:, :2].max(axis=0) + half
    xs, ys = (np.arange(lo[k] + 0.5 * GRID, hi[k], GRID) for k in range(2))
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    xy = np.column_stack([X.ravel(), Y.ravel()])
    under = underside(b, kind, xy, half)
    xy, under = xy[np.isfinite(under)], under[np.isfinite(under)]
    gap = under - ground_under(env, xy)
    foot = np.isfinite(gap) & (gap < FOOT)
    if not foot.any():
        return {"footprint": 0.0, "contact_share": 0.0, "clearance": None, "inside_share": 0.0, "depth": 0.0}
    g = gap[foot]
    return {"footprint": round(float(foot.sum() * GRID * GRID), 3),
            "contact_share": round(float(np.mean(g < CONTACT)), 4), "clearance": round(float(g.mean()), 4),
            "inside_share": round(float(np.mean(g < -CONTACT)), 4),
            "depth": round(float(np.mean(np.clip(-g, 0.0, None))), 4)}


class _Enough(Exception):
    """Raised from a join hook: the run has what it is measured on."""


def _stops(rows) -> dict:
    """How many of ``rows`` (growth rows) stopped for each reason."""
    return dict(sorted(Counter(r["stop_reason"] for r in rows).items()))


def _done(n: int, height: float, goal_z: float) -> bool:
    return n >= MEASURE_AT and height >= goal_z


def run_fireant3d(sc) -> dict:
    """One FireAnt3D run (``sim.build.run``): its heights, and its structure after ``MEASURE_AT`` robots."""
    from ..sim.build import run

    heights, at = [], {}

    def on_robot(res, world):
        st = res.structure
        heights.append(round(float(st.spheres[:, :, 2].max()), 4))
        if st.n_robots <= MEASURE_AT:  # the structure of the first MEASURE_AT (or of all, if fewer)
            env = st.env_bonds()
            at.update(spheres=st.spheres.reshape(-1, 3).copy(), env_bonds=len(env),
                      env_bodies=len({b.a[0] for b in env}), stops=_stops(res.rows))
        if _done(st.n_robots, heights[-1], sc.goal[2]):
            raise _Enough

    try:
        run(sc, on_robot=on_robot)
    except _Enough:
        pass
    return {"heights": heights, "bodies": at["spheres"], "kind": "sphere", **{k: at[k] for k in
            ("env_bonds", "env_bodies", "stops")}}


def run_cube(sc, env_rule: str) -> dict:
    """One lattice run (``core.lattice_build.run``, cells by ``env_rule``): its heights, and its first modules."""
    from ..core import lattice_build

    holder = {}

    def on_join(res, row):
        holder["res"] = res
        if _done(len(res.cells), row["height"], sc.goal[2]):
            raise _Enough

    try:
        lattice_build.run(sc, params=lattice_build.LatticeParams(env_rule=env_rule), on_join=on_join)
    except _Enough:
        pass
    res = holder["res"]
    n = min(MEASURE_AT, len(res.cells))
    env = [(a, f) for a, f, b in res.bonds if b is None and a < n]
    return {"heights": [r["height"] for r in res.rows], "bodies": res.centers[:n], "kind": "cube",
            "env_bonds": len(env), "env_bodies": len({a for a, _ in env}), "stops": _stops(res.rows[:n])}


def one_run(case: str, robot: str, seed: int) -> dict:
    """Build one case with one robot for one seed; its record."""
    from ..core.layout import layout

    sc = case_scenario(case, robot, seed)
    t0 = time.process_time()
    kind, rule = VARIANTS[robot]
    got = run_fireant3d(sc) if kind == "fireant3d" else run_cube(sc, rule)
    cpu = round(time.process_time() - t0, 1)
    hs, goal_z = got["heights"], float(sc.goal[2])
    bodies = np.round(got["bodies"], 3)  # as stored: ``measure`` gives the same measures from the record
    n = min(MEASURE_AT, len(hs))
    rec = {"run_id": f"{case}-{robot}-s{seed}", "case": case, "robot": robot, "seed": seed,
           "F": sc.params.F, "goal_z": goal_z, "joined": len(hs), "measured_at": n,
           "robots_to_goal": next((i + 1 for i, h in enumerate(hs) if h >= goal_z), None),
           "height_at": hs[n - 1], "env_bonds": got["env_bonds"], "env_bodies": got["env_bodies"],
           "stops_at": got["stops"], **conformance(layout(sc).env, got["kind"], bodies),
           "cpu_s": cpu, "heights": hs, "bodies": bodies.tolist()}
    return rec


def cmd_run(args) -> int:
    """``run``: the cases, robots and seeds not yet recorded, packed into ``RECORDS`` after every run."""
    recs = archive.read(RECORDS) if RECORDS.exists() and not args.fresh else []
    done = {r["run_id"] for r in recs}
    for seed in range(args.first, args.seeds):
        for case in args.cases:
            for robot in args.robots:
                if f"{case}-{robot}-s{seed}" in done:
                    continue
                rec = one_run(case, robot, seed)
                recs.append(rec)
                recs.sort(key=lambda r: (list(CASES).index(r["case"]), ROBOT_KINDS.index(r["robot"]), r["seed"]))
                print(f"{rec['run_id']:>22}: {rec['joined']} joined, to goal {rec['robots_to_goal']}, "
                      f"env bonds {rec['env_bonds']}, contact {rec['contact_share']:.2f}, clearance "
                      f"{rec['clearance']}, {rec['cpu_s']} s cpu", flush=True)
                RECORDS.parent.mkdir(parents=True, exist_ok=True)
                archive.pack(recs, RECORDS)
    print(f"{len(recs)} records in {RECORDS}")
    return 0


def cmd_measure(args) -> int:
    """``measure``: the footprint measures of every record again, from its stored bodies (runs nothing)."""
    from ..core.layout import layout

    recs = archive.read(RECORDS)
    envs = {}
    for r in recs:
        if r["case"] not in envs:
            envs[r["case"]] = layout(case_scenario(r["case"], r["robot"], 0)).env
        r.update(conformance(envs[r["case"]], "sphere" if r["robot"] == "fireant3d" else "cube", r["bodies"]))
    archive.pack(recs, RECORDS)
    print(f"measured {len(recs)} records in {RECORDS}")
    return 0


def _med(v) -> str:
    v = [x for x in v if x is not None]
    return f"{statistics.median(v):.2f} ({min(v):.2f}-{max(v):.2f})" if v else "-"


def table(recs: list[dict]) -> str:
    """A Markdown table: per case and robot, medians (ranges) over the seeds."""
    lines = [f"| case | robot | seeds | robots to goal (reached) | env bonds at {MEASURE_AT} | robots bonded to it "
             "| footprint | contact share | clearance | inside share |", "|---|---|---|---|---|---|---|---|---|---|"]
    for case in CASES:
        for robot in ROBOT_KINDS:
            rs = [r for r in recs if r["case"] == case and r["robot"] == robot]
            if not rs:
                continue
            reached = sum(r["robots_to_goal"] is not None for r in rs)
            lines.append(f"| {case} | {robot} | {len(rs)} | {_med([r['robots_to_goal'] for r in rs])} "
                         f"({reached}/{len(rs)}) | {_med([r['env_bonds'] for r in rs])} | "
                         f"{_med([r['env_bodies'] for r in rs])} | {_med([r['footprint'] for r in rs])} | "
                         f"{_med([r['contact_share'] for r in rs])} | {_med([r['clearance'] for r in rs])} | "
                         f"{_med([r['inside_share'] for r in rs])} |")
    return "\n".join(lines)


def _boxes(ax, recs, key: str, label: str) -> None:
    """Boxes of ``key`` per case, the two robots side by side, each seed a dot."""
    cases = [c for c in CASES if any(r["case"] == c for r in recs)]
    colors = {"fireant3d": "#e07020", "cube": "#3070b0", "cube-center": "#60a060"}
    for j, robot in enumerate(ROBOT_KINDS):
        data = [[r[key] for r in recs if r["case"] == c and r["robot"] == robot and r[key] is not None]
                for c in cases]
        pos = np.arange(len(cases)) * (len(ROBOT_KINDS) + 1) + j
        bp = ax.boxplot([d or [np.nan] for d in data], positions=pos, widths=0.7, patch_artist=True)
        for patch in bp["boxes"]:
            patch.set(facecolor=colors[robot], alpha=0.35)
        for p, d in zip(pos, data):
            ax.plot(np.full(len(d), p) + np.linspace(-0.15, 0.15, len(d)), d, "o", ms=3, color=colors[robot])
        ax.plot([], [], "s", color=colors[robot], alpha=0.6, label=robot)
    ax.set_xticks(np.arange(len(cases)) * (len(ROBOT_KINDS) + 1) + 0.5 * (len(ROBOT_KINDS) - 1), cases)
    ax.set_ylabel(label)
    ax.legend(fontsize=8)


def cmd_figures(args) -> int:
    """``figures``: the table and the study's figures from the records (runs nothing)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    recs = archive.read(RECORDS)
    print(table(recs))
    seeds = sorted({r["seed"] for r in recs})
    note = f"{len(seeds)} seeds, after {MEASURE_AT} robots"
    FIGURES.mkdir(parents=True, exist_ok=True)
    figs = {"uneven_contact.png": [("env_bonds", "robot-environment bonds"),
                                   ("contact_share", f"share of the footprint within {CONTACT:g} of the ground")],
            "uneven_clearance.png": [("clearance", "mean gap under the footprint (sphere radii)"),
                                     ("depth", "mean depth inside the ground under it (sphere radii)")],
            "uneven_goal.png": [("robots_to_goal", f"robots to reach the goal's height (of {BUDGET})")]}
    for name, panels in figs.items():
        fig, axes = plt.subplots(1, len(panels), figsize=(5.2 * len(panels), 4))
        for ax, (key, label) in zip(np.atleast_1d(axes), panels):
            _boxes(ax, recs, key, label)
            ax.set_title(note if key != "robots_to_goal" else f"{len(seeds)} seeds; a run that did not reach it "
                         "is left out", fontsize=9)
        fig.tight_layout()
        fig.savefig(FIGURES / name, dpi=110)
        plt.close(fig)
        print(f"wrote {FIGURES / name}")
    out = FIGURES / "uneven_sections.png"
    draw_sections(plt, recs, out)
    print(f"wrote {out}")
    return 0


def draw_sections(plt, recs: list[dict], out: Path, case: str = "boulders", seed: int = 0) -> None:
    """Seed ``seed`` of ``case`` for each robot, seen from the side (x right, z up).

    The bodies within ``BAND`` of y = y0 (the bodies' median y), the ground's section at y0 and its highest
    over every y those bodies reach.
    """
    from matplotlib.patches import Circle, Rectangle

    fig, axes = plt.subplots(1, len(ROBOT_KINDS), figsize=(5.5 * len(ROBOT_KINDS), 4.2))
    for ax, robot in zip(axes, ROBOT_KINDS):
        rec = next((r for r in recs if r["case"] == case and r["robot"] == robot and r["seed"] == seed), None)
        if rec is None:
            continue
        sc = case_scenario(case, robot, seed)
        from ..core.layout import layout

        env = layout(sc).env
        b = np.asarray(rec["bodies"]).reshape(-1, 3)
        y0 = float(np.median(b[:, 1]))
        xs = np.linspace(b[:, 0].min() - 6, b[:, 0].max() + 6, 500)
        h = 0.5 * cube.EDGE if robot != "fireant3d" else 1.0
        band = np.linspace(y0 - BAND - h, y0 + BAND + h, 41)  # every y the drawn bodies reach
        X, Y = np.meshgrid(xs, band, indexing="ij")
        top = ground_under(env, np.column_stack([X.ravel(), Y.ravel()])).reshape(X.shape).max(axis=1)
        ax.fill_between(xs, top, -1.5, color="#dcdcd4", label=f"ground's highest, y {band[0]:.1f} to {band[-1]:.1f}")
        ax.fill_between(xs, ground_under(env, np.column_stack([xs, np.full_like(xs, y0)])), -1.5,
                        color="#a0a098", label=f"ground at y = {y0:.1f}")
        near = b[np.abs(b[:, 1] - y0) < BAND]
        h = 0.5 * cube.EDGE
        for c in near[np.argsort(-np.abs(near[:, 1] - y0))]:
            if robot != "fireant3d":
                ax.add_patch(Rectangle((c[0] - h, c[2] - h), 2 * h, 2 * h, fc="#3070b0", ec="#103050", alpha=0.6))
            else:
                ax.add_patch(Circle((c[0], c[2]), 1.0, fc="#e07020", ec="#703010", lw=0.4, alpha=0.7))
        ax.axhline(rec["goal_z"], ls=":", color="k", lw=0.8)
        ax.set_xlim(xs[0], xs[-1])
        ax.set_ylim(-1.5, rec["goal_z"] + 4)
        ax.set_aspect("equal")
        ax.set_title(f"{robot}, {case}, seed {seed}: first {rec['measured_at']} robots (within {BAND:g} of "
                     f"y = {y0:.1f}); "
                     f"clearance {rec['clearance']}", fontsize=8)
        ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    """The command: ``run``, ``measure`` or ``figures``."""
    ap = Parser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    for name in ("run", "measure", "figures"):
        p = sub.add_parser(name)
        p.add_argument("--cases", nargs="+", default=list(CASES), choices=list(CASES))
        p.add_argument("--robots", nargs="+", default=list(ROBOT_KINDS), choices=list(ROBOT_KINDS))
        p.add_argument("--seeds", type=pos_int, default=10, help="(run) seeds first..seeds-1")
        p.add_argument("--first", type=nonneg_int, default=0, help="(run) the first seed")
        p.add_argument("--fresh", action="store_true", help="(run) start the records anew")
    args = ap.parse_args(argv)
    return {"run": cmd_run, "measure": cmd_measure, "figures": cmd_figures}[args.cmd](args)
