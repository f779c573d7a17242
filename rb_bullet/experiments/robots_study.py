"""The four structures with either robot: the lattice module (``cube``) beside FireAnt3D at the paper's cells.

The cube's records are made by the sweep, one folder, then packed::

    for p in tower-F chain-F cantilever-F table1; do
        python tools/sweep.py --preset $p --robot cube --seeds 10 --robots 100 --out runs/robots-cube
    done
    python -m rb_bullet.experiments.archive runs/robots-cube docs/records/robots-cube.jsonl.gz
    python tools/robots_study.py --records docs/records --figures docs/figures

FireAnt3D's side is read from stored records of today's defaults (``SOURCES``): the towers and
chains of 100 robots (``m100-tower-F``, ``m100-chain-F``), the cantilevers of 60 robots and the
bridges of at most 100 robots of the scorecard's matrix (``results-matrix``, ``docs/results10.md``).
A record is found by its run id (``experiments.sweep.preset`` at ``MODEL``, seeds 0 .. n-1), so a
file's other runs are never mixed in. The cantilevers are compared at N = 60 robots (each cube run's
growth list read at its 60th module; a module's first 60 joins do not depend on the budget), the
cube's 100 beside them.

The report (markdown, printed or ``--markdown``) and the figures read records only:
``robots_structures.png`` (the metric and the peak stress against F, medians and quartiles over
the seeds, per structure, both robots), ``robots_growth.png`` (the metric against N at F = 10) and
``robots_table1.png`` (success rate and the Weibull median of robots to cross, ``experiments.table1``,
per Table 1 cell, both robots). Bad input: one line on stderr, exit status 2.

Units: lengths in sphere radii, stresses in sphere weights per sphere radius squared (both robots'
trusses: ``core.truss``, ``core.lattice_truss``).
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

#: The structures, each with its preset of the paper's cells (``experiments.sweep.PRESETS``).
PRESETS = {"tower": "tower-F", "chain": "chain-F", "cantilever": "cantilever-F", "bridge": "table1"}
#: FireAnt3D's stored records of today's defaults: structure -> (file in the records folder, robot budget).
SOURCES = {"tower": ("m100-tower-F.jsonl.gz", 100), "chain": ("m100-chain-F.jsonl.gz", 100),
           "cantilever": ("results-matrix.jsonl.gz", 60), "bridge": ("results-matrix.jsonl.gz", 100)}
#: The cube's records (``robot = cube``), every structure at this budget.
CUBE_FILE, CUBE_ROBOTS = "robots-cube.jsonl.gz", 100
#: The readings of both robots' records (today's defaults; the cube takes only recruit_rule and force_unit).
MODEL = {"moment_unit": "diameter", "reversal": "undo"}
BRIDGE_MODEL = {**MODEL, "gap_measure": "axes"}
#: Where the cantilevers are compared: FireAnt3D's budget there.
COMPARE_N = {"cantilever": 60}
ROBOTS = ("fireant3d", "cube")
COLORS = {"fireant3d": "tab:orange", "cube": "tab:blue"}
LABELS = {"fireant3d": "FireAnt3D", "cube": "lattice module (cube)"}


def specs(structure: str, robot: str, seeds, robots: int | None = None) -> list:
    """The sweep's specs of one structure's paper cells for one robot (``robots``: its budget here)."""
    from . import sweep

    budget = robots or (CUBE_ROBOTS if robot == "cube" else SOURCES[structure][1])
    return sweep.preset(PRESETS[structure], seeds, robots=budget,
                        model=BRIDGE_MODEL if structure == "bridge" else MODEL, robot=robot)


def cell_key(rec) -> tuple:
    """A record's (or spec's) cell: ``(F, B, J, gap)``."""
    get = rec.get if isinstance(rec, dict) else lambda k: getattr(rec, k)
    return (float(get("F")), float(get("B")), int(get("J")), None if get("gap") is None else float(get("gap")))


def cells(records: list[dict], structure: str, robot: str, seeds) -> tuple[dict, int]:
    """``{cell: [records by seed]}`` of the runs the specs name and ``records`` hold, and how many are missing.

    A record that raised counts as missing.
    """
    by_id = {r["run_id"]: r for r in records if not r.get("error")}
    out, missing = {}, 0
    for s in specs(structure, robot, seeds):
        out.setdefault(cell_key(s), [])
        if s.run_id in by_id:
            out[cell_key(s)].append(by_id[s.run_id])
        else:
            missing += 1
    return out, missing


def at_n(rec: dict, key: str, n: int | None) -> float:
    """A record's ``value`` or ``peak_stress`` after its ``n``-th robot (its last when it has fewer; None: last)."""
    if n is None:
        return float(rec[key])
    series = rec["growth"]["value" if key == "value" else key]
    return float(series[min(n, len(series)) - 1])


def quartiles(values) -> tuple[float, float, float]:
    """Median and the 25th and 75th percentiles."""
    q1, med, q3 = np.percentile(np.asarray(values, float), [25, 50, 75])
    return float(med), float(q1), float(q3)


def structure_table(records: list[dict], structure: str, seeds, n: int | None = None) -> list[dict]:
    """Per F cell and robot: runs, the metric's and the peak stress's quartiles (after ``n`` robots)."""
    rows = []
    for robot in ROBOTS:
        by_cell, _ = cells(records, structure, robot, seeds)
        for cell, recs in sorted(by_cell.items()):
            if not recs:
                continue
            rows.append({"robot": robot, "F": cell[0], "runs": len(recs), "metric": recs[0]["metric"],
                         "value": quartiles([at_n(r, "value", n) for r in recs]),
                         "stress": quartiles([at_n(r, "peak_stress", n) for r in recs])})
    return rows


def power_laws(rows: list[dict]) -> dict:
    """Per robot: the exponents of the median metric and median peak stress against F (``analysis.power_fit``)."""
    from .analysis import power_fit

    out = {}
    for robot in ROBOTS:
        mine = [r for r in rows if r["robot"] == robot]
        if len(mine) >= 2:
            F = [r["F"] for r in mine]
            out[robot] = {"value": power_fit(F, [r["value"][0] for r in mine]),
                          "stress": power_fit(F, [r["stress"][0] for r in mine])}
    return out


def bridge_table(records: list[dict], seeds) -> list[dict]:
    """Per Table 1 cell (the paper's order): each robot's ``table1.cell_stats``, or None without records."""
    from . import table1

    per = {robot: cells(records, "bridge", robot, seeds)[0] for robot in ROBOTS}
    out = []
    for cell in per["fireant3d"]:
        out.append({"cell": cell, **{robot: table1.cell_stats(per[robot][cell]) if per[robot].get(cell) else None
                                     for robot in ROBOTS}})
    return out


def _q(t: tuple, digits: int = 1) -> str:
    return f"{t[0]:.{digits}f} [{t[1]:.{digits}f}, {t[2]:.{digits}f}]"


def _cell_name(cell: tuple) -> str:
    return f"F={cell[0]:g} B={cell[1]:g} J={cell[2]} gap {cell[3]:g}"


def markdown(records: list[dict], seeds) -> str:
    """The report: per structure and F, both robots' medians [quartiles]; the power laws; Table 1's cells."""
    lines = []
    for s in ("tower", "chain", "cantilever"):
        n = COMPARE_N.get(s)
        rows = structure_table(records, s, seeds, n)
        if not rows:
            continue
        at = f" after N = {n} robots" if n else " (100 robots)"
        lines += [f"**{s}**{at}: {rows[0]['metric']} and peak stress, median [quartiles] over the seeds", "",
                  "| F | FireAnt3D " + rows[0]["metric"] + " | cube " + rows[0]["metric"] +
                  " | FireAnt3D peak stress | cube peak stress |", "|---|---|---|---|---|"]
        by = {(r["robot"], r["F"]): r for r in rows}
        for F in sorted({r["F"] for r in rows}):
            a, b = by.get(("fireant3d", F)), by.get(("cube", F))
            lines.append(f"| {F:g} | " + " | ".join(_q(x[k]) if x else "-" for k in ("value", "stress")
                                                    for x in (a, b)) + " |")
        laws = power_laws(rows)
        lines += ["", "; ".join(f"{LABELS[r]}: {rows[0]['metric']} ~ F^{v['value']['p']:.2f} "
                                f"(R^2 {v['value']['r2']:.2f}), peak stress ~ F^{v['stress']['p']:.2f} "
                                f"(R^2 {v['stress']['r2']:.2f})" for r, v in laws.items()), ""]
        full = [r for r in structure_table(records, s, seeds) if r["robot"] == "cube"] if n else []
        if full:
            lines += ["The cube at 100 modules: " + ", ".join(
                f"F = {r['F']:g}: {r['metric']} {r['value'][0]:.1f}, stress {r['stress'][0]:.1f}" for r in full), ""]
    rows = bridge_table(records, seeds)
    if rows:
        lines += ["**bridge** (Table 1's cells, at most 100 robots): success rate (crossed with fewer than 100) "
                  "and the Weibull median of robots to cross", "",
                  "| cell | FireAnt3D success | FireAnt3D median | cube success | cube median |",
                  "|---|---|---|---|---|"]
        for r in rows:
            cols = []
            for robot in ROBOTS:
                st = r[robot]
                cols += ["-", "-"] if st is None else [
                    f"{st['success_rate'] * 100:.0f}% ({st['crossed']}/{st['runs']})",
                    "-" if st["median"] is None else f"{st['median']:.1f}"]
            lines.append(f"| {_cell_name(r['cell'])} | " + " | ".join(cols) + " |")
        wins = {robot: sum(1 for r in rows if r[robot] and r[other] and r[robot]["success_rate"] >
                           r[other]["success_rate"]) for robot, other in (ROBOTS, ROBOTS[::-1])}
        lines += ["", f"Higher success: FireAnt3D in {wins['fireant3d']} cells, the cube in {wins['cube']} "
                      f"(of {len(rows)})."]
    return "\n".join(lines) + "\n"


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def figure_structures(records: list[dict], seeds, path: Path) -> None:
    """The metric (top) and the peak stress (bottom) against F, per structure, both robots."""
    from matplotlib.ticker import NullFormatter

    plt = _plt()
    fig, ax = plt.subplots(2, 3, figsize=(12, 6.6))
    for j, s in enumerate(("tower", "chain", "cantilever")):
        n = COMPARE_N.get(s)
        series = [(robot, n, "o-") for robot in ROBOTS]
        if n:
            series.append(("cube", None, "s--"))
        for robot, at, style in series:
            rows = [r for r in structure_table(records, s, seeds, at) if r["robot"] == robot]
            if not rows:
                continue
            F = np.array([r["F"] for r in rows])
            label = LABELS[robot] + ("" if not n else f", N = {at or CUBE_ROBOTS}")
            for i, key in enumerate(("value", "stress")):
                med = np.array([r[key][0] for r in rows])
                err = np.array([[r[key][0] - r[key][1], r[key][2] - r[key][0]] for r in rows]).T
                ax[i, j].errorbar(F * (1.04 if robot == "cube" else 1 / 1.04), med, yerr=err, fmt=style,
                                  color=COLORS[robot], capsize=3, label=label,
                                  mfc="white" if style.startswith("s") else COLORS[robot])
        metric = {"tower": "height", "chain": "depth", "cantilever": "reach"}[s]
        if s == "tower":   # the goal a tower climbs to: a module that reaches it stops there
            from ..core.config import get

            ax[0, j].axhline(get(s).goal[2], color="k", ls=":", lw=1, label="goal")
        ax[0, j].set(title=f"{s}" + (f" (compared at N = {n})" if n else " (100 robots)"), xscale="log",
                     ylabel=f"{metric} (sphere radii)")
        ax[1, j].set(xscale="log", yscale="log", xlabel="F (sphere weights)",
                     ylabel="peak stress (weights / radius$^2$)")
        for a in ax[:, j]:
            a.set_xticks(list(_paper_f()))
            a.set_xticklabels([f"{f:g}" for f in _paper_f()])
            a.xaxis.set_minor_formatter(NullFormatter())
            a.grid(alpha=0.3)
        ax[0, j].legend(fontsize=8)
    fig.suptitle(f"The four structures' F cells (B = 3, J = 5), medians and quartiles over {len(list(seeds))} seeds",
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _paper_f():
    from .sweep import PAPER_F

    return PAPER_F


def figure_growth(records: list[dict], seeds, path: Path, F: float = 10.0) -> None:
    """The metric against N at one F (median and quartiles over the seeds), per structure, both robots."""
    plt = _plt()
    fig, ax = plt.subplots(1, 3, figsize=(12, 3.6))
    for j, s in enumerate(("tower", "chain", "cantilever")):
        for robot in ROBOTS:
            recs = cells(records, s, robot, seeds)[0].get((F, 3.0, 5, None), [])
            if not recs:
                continue
            n = min(len(r["growth"]["value"]) for r in recs)
            v = np.array([r["growth"]["value"][:n] for r in recs])
            q1, med, q3 = np.percentile(v, [25, 50, 75], axis=0)
            x = np.arange(1, n + 1)
            ax[j].plot(x, med, color=COLORS[robot], label=LABELS[robot])
            ax[j].fill_between(x, q1, q3, color=COLORS[robot], alpha=0.25, lw=0)
        ax[j].set(title=f"{s}, F = {F:g}", xlabel="N (robots joined)",
                  ylabel={"tower": "height", "chain": "depth", "cantilever": "reach"}[s] + " (sphere radii)")
        ax[j].grid(alpha=0.3)
        ax[j].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def figure_table1(records: list[dict], seeds, path: Path) -> None:
    """Success rate (top) and the Weibull median of robots to cross (bottom) per Table 1 cell, both robots."""
    plt = _plt()
    rows = bridge_table(records, seeds)
    fig, ax = plt.subplots(2, 1, figsize=(12, 6.4), sharex=True)
    x = np.arange(len(rows))
    for k, robot in enumerate(ROBOTS):
        dx = (k - 0.5) * 0.38
        rate = [100 * r[robot]["success_rate"] if r[robot] else np.nan for r in rows]
        ax[0].bar(x + dx, rate, 0.38, color=COLORS[robot], label=LABELS[robot])
        med = np.array([r[robot]["median"] if r[robot] and r[robot]["median"] is not None else np.nan for r in rows])
        ax[1].plot(x + dx, med, "o", color=COLORS[robot], label=LABELS[robot])
        none = [i for i, r in enumerate(rows) if r[robot] and r[robot]["median"] is None]
        ax[1].plot(x[none] + dx, np.full(len(none), 100.0), "x", color=COLORS[robot], ms=8,
                   label=f"{LABELS[robot]}: none crossed" if none else None)
    ax[0].set(ylabel="success (% crossed with < 100)", ylim=(0, 128), yticks=[0, 20, 40, 60, 80, 100])
    found = [r[robot]["median"] for r in rows for robot in ROBOTS if r[robot] and r[robot]["median"] is not None]
    ax[1].set(ylabel="robots to cross (Weibull median)", yscale="log" if found else "linear")
    ax[1].axhline(100, color="k", ls=":", lw=1, label="the budget (100); a median above it is the fit's")
    for a in ax:
        a.grid(alpha=0.3, axis="y")
        for i in range(3, len(rows), 3):
            a.axvline(i - 0.5, color="k", lw=0.5, alpha=0.4)
    handles, labels = ax[1].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=len(labels), fontsize=8, frameon=False)
    ax[1].set_xticks(x)
    ax[1].set_xticklabels([f"{r['cell'][3]:g}" for r in rows], fontsize=8)
    ax[1].set_xlabel("gap (sphere radii), under each Table 1 row's F, B, J")
    for i in range(0, len(rows), 3):   # each row of Table 1 names its three gaps' cells once
        c = rows[i]["cell"]
        ax[0].text(i + 1, 114, f"F={c[0]:g} B={c[1]:g} J={c[2]}", ha="center", fontsize=8)
    fig.suptitle(f"Table 1's cells, both robots, {len(list(seeds))} seeds, at most 100 robots", fontsize=10)
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    fig.savefig(path, dpi=110)
    plt.close(fig)


def load(folder: Path) -> list[dict]:
    """The cube's and FireAnt3D's records in ``folder`` (``CUBE_FILE`` and ``SOURCES``' files).

    Raises:
        ValueError: a file missing or not a records file (the message names it).
    """
    from . import archive

    recs = []
    for name in dict.fromkeys([CUBE_FILE] + [f for f, _ in SOURCES.values()]):
        path = folder / name
        if not path.is_file():
            raise ValueError(f"--records {folder}: no {name} there")
        recs += archive.read(path)
    return recs


def main(argv=None) -> int:
    """The command: read the records, print (or write) the report, draw the figures."""
    from ..cli import Parser, die, pos_int

    ap = Parser(prog="python tools/robots_study.py", description=__doc__.split("\n")[0])
    ap.add_argument("--records", default="docs/records", help="the folder of the packed records (docs/records)")
    ap.add_argument("--seeds", type=pos_int, default=10, help="seeds 0 .. N-1 of every cell (default 10)")
    ap.add_argument("--figures", metavar="DIR", help="draw the figures into this folder")
    ap.add_argument("--markdown", metavar="PATH", help="write the report here (default: print it)")
    args = ap.parse_args(argv)
    folder = Path(args.records)
    if not folder.is_dir():
        die(f"--records {folder}: not a folder")
    for flag, p in (("--figures", args.figures and Path(args.figures)),
                    ("--markdown", args.markdown and Path(args.markdown).resolve().parent)):
        if p and not p.is_dir():
            die(f"{flag} {p}: not a folder")
    try:
        recs = load(folder)
    except ValueError as e:
        die(str(e))
    seeds = range(args.seeds)
    text = markdown(recs, seeds)
    if args.markdown:
        from ..core.atomic import atomic_write

        atomic_write(Path(args.markdown), text)
    else:
        sys.stdout.write(text)
    if args.figures:
        out = Path(args.figures)
        for name, draw in (("robots_structures.png", figure_structures), ("robots_growth.png", figure_growth),
                           ("robots_table1.png", figure_table1)):
            draw(recs, seeds, out / name)
            print(f"wrote {out / name}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
