"""Multi-origin bridges with misalignment: both robots on a bridge whose far ledge is turned and moved sideways.

The paper (section 1): "A latticed approach is problematic for structures
starting from more than one location; misalignments are likely without
careful alignment of all starting locations". The study puts it to the test
on the bridge (section 4.4), built from both ledges at once: the far ledge
turned about the vertical by ``far_yaw`` (``YAWS``, degrees) and moved along
its edge by ``far_offset`` (``OFFSETS``: 0 and half a module, 1.2 sphere
radii) (``core.envspec.EnvSpec``), at gaps 20 and 25, Table 1's row F = 25,
B = 3, J = 5, at most ``ROBOTS`` robots, for FireAnt3D (``sim.loop``) and
the lattice module (``core.lattice_pair``: each side on the lattice of its
own ledge).

One record per run (flat, ``archive.pack``'s form): the robot, gap, angle,
offset and seed; ``crossed``, ``robots_to_cross`` and ``robots`` (the robots
added); ``halves_bonded``, whether a robot of one side bonded to one of the
other; the end, the stop reasons, the reach, the peak stress; ``cpu_s``.
``main`` runs a grid seed-major (every cell's seed 0 first), skips the runs
its archive holds and packs the archive after every run, so a stop keeps
what was done; ``figure`` draws success rate and robots to cross against the
angle.

    python tools/misaligned_study.py run --robot cube --seeds 20 --out runs/misaligned-cube.jsonl.gz
    python tools/misaligned_study.py figure docs/records/robots-misaligned.jsonl.gz docs/figures/robots_misaligned.png
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import sys
import time
from itertools import product
from pathlib import Path

from ..cli import Parser

#: Table 1's row that crosses most often (F, B, J): 100% at gaps 20 and 25, 99% at 30, the lowest medians.
FBJ = (25.0, 3.0, 5)
GAPS = (20.0, 25.0)
YAWS = (0.0, 5.0, 15.0, 30.0, 45.0)
#: 0 and half a module (``cube.EDGE / 2``), in sphere radii.
OFFSETS = (0.0, 1.2)
#: The most robots a run adds (the paper's bridge fails at N >= 100).
ROBOTS = 100
ROBOT_KINDS = ("fireant3d", "cube")


class StudyError(ValueError):
    """A bad argument of the study's command."""


def scenario(gap: float, yaw: float, offset: float, seed: int, robots: int = ROBOTS):
    """The bridge scenario of one run (``core.config.Scenario``), the far ledge turned and offset."""
    from ..core.config import get

    F, B, J = FBJ
    sc = get("bridge").with_overrides(robots=robots, F=F, B=B, J=J, gap=gap, seed=seed)
    return dataclasses.replace(sc, environment=dataclasses.replace(sc.environment, far_yaw=float(yaw),
                                                                   far_offset=float(offset)))


def run_id(robot: str, gap: float, yaw: float, offset: float, seed: int, robots: int) -> str:
    """A stable id: a hash of the run's fields."""
    text = json.dumps({"robot": robot, "gap": float(gap), "far_yaw": float(yaw), "far_offset": float(offset),
                       "seed": int(seed), "robots": int(robots), "FBJ": list(FBJ)}, sort_keys=True)
    return "mis-" + hashlib.sha1(text.encode()).hexdigest()[:12]


def run_one(robot: str, gap: float, yaw: float, offset: float, seed: int, robots: int = ROBOTS) -> dict:
    """Run one bridge and return its record (see the module docstring)."""
    from ..core.version import __version__

    sc = scenario(gap, yaw, offset, seed, robots)
    t0, c0 = time.perf_counter(), time.process_time()
    if robot == "fireant3d":
        from ..sim import loop

        res = loop.run(sc)
        st = res.structure
        sides = [r["side"] for r in res.robot_info]
        bonded = any(sides[b.a[0]] != sides[b.b[0]] for b in st.robot_bonds())
    else:
        from ..core import lattice_pair

        res = lattice_pair.run(sc)
        sides = [r["side"] for r in res.robot_info]
        bonded = any(b is not None and sides[a] != sides[b] for a, _, b in res.bonds)
    s = res.summary()
    F, B, J = FBJ
    return {"run_id": run_id(robot, gap, yaw, offset, seed, robots), "robot": robot, "gap": float(gap),
            "far_yaw": float(yaw), "far_offset": float(offset), "seed": int(seed), "F": F, "B": B, "J": J,
            "max_robots": int(robots), "robots": len(res.rows), "joined": s["joined"],
            "crossed": bool(s["crossed"]), "robots_to_cross": s["robots_to_cross"], "halves_bonded": bool(bonded),
            "end": s["end"], "stop_reasons": s["stop_reasons"], "reach": s["reach"],
            "peak_stress": round(float(s["peak_stress"]), 6),
            "cpu_s": round(time.process_time() - c0, 3), "wall_s": round(time.perf_counter() - t0, 3),
            "version": __version__}


def cells(robots_kinds, gaps, yaws, offsets, seeds) -> list[tuple]:
    """The grid's runs ``(robot, gap, yaw, offset, seed)``, seed-major."""
    return [(r, g, y, o, s) for s, r, g, y, o in product(seeds, robots_kinds, gaps, yaws, offsets)]


def study(out: str | Path, robots_kinds=ROBOT_KINDS, seeds=range(20), gaps=GAPS, yaws=YAWS, offsets=OFFSETS,
          robots: int = ROBOTS, log=None, deadline: float | None = None) -> list[dict]:
    """Run the grid's runs that ``out`` lacks, packing ``out`` after each; returns every record.

    Args:
        out: the archive (``.jsonl.gz``), read first when it exists.
        deadline: a ``time.time()`` after which no run is started (None: none).
    """
    from .archive import pack, read

    out = Path(out)
    records = read(out) if out.exists() else []
    have = {r["run_id"] for r in records}
    for robot, g, y, o, s in cells(robots_kinds, gaps, yaws, offsets, seeds):
        if run_id(robot, g, y, o, s, robots) in have:
            continue
        if deadline is not None and time.time() > deadline:
            break
        rec = run_one(robot, g, y, o, s, robots)
        records.append(rec)
        have.add(rec["run_id"])
        pack(records, out)
        if log is not None:
            log(f"{robot} gap {g:g} yaw {y:g} offset {o:g} seed {s}: crossed {rec['crossed']} "
                f"at {rec['robots_to_cross']} ({rec['robots']} robots, {rec['cpu_s']:.1f} s)")
    return records


def summarize(records: list[dict]) -> list[dict]:
    """Per robot, gap, angle and offset: runs, crossed, success rate, median robots to cross, halves bonded."""
    import numpy as np

    groups: dict = {}
    for r in records:
        groups.setdefault((r["robot"], r["gap"], r["far_yaw"], r["far_offset"]), []).append(r)
    out = []
    for (robot, g, y, o), rs in sorted(groups.items()):
        ok = [r["robots_to_cross"] for r in rs if r["crossed"] and r["robots_to_cross"] < ROBOTS]
        out.append({"robot": robot, "gap": g, "far_yaw": y, "far_offset": o, "runs": len(rs), "crossed": len(ok),
                    "success_rate": len(ok) / len(rs), "median_to_cross": float(np.median(ok)) if ok else None,
                    "halves_bonded": sum(r["halves_bonded"] for r in rs) / len(rs)})
    return out


def figure(records: list[dict], path: str | Path) -> Path:
    """Success rate and median robots to cross against the angle: a column per robot, a row per measure.

    Each gap a color, each offset a line style, each line moved sideways by up to 0.6 degrees so that lines
    that coincide stay apart; the robots to cross are the crossed runs' median (hollow: fewer than 10).
    """
    import matplotlib
    import numpy as np

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = summarize(records)
    kinds = [k for k in ROBOT_KINDS if any(r["robot"] == k for r in rows)]
    fig, axes = plt.subplots(2, len(kinds), figsize=(5.2 * len(kinds), 7.0), sharex=True, sharey="row",
                             squeeze=False)
    names = {"fireant3d": "FireAnt3D", "cube": "lattice module"}
    colors = {20.0: "tab:blue", 25.0: "tab:red"}
    styles = {0.0: "-", 1.2: "--"}
    for col, kind in enumerate(kinds):
        gaps, offs = sorted({r["gap"] for r in rows}), sorted({r["far_offset"] for r in rows})
        for gi, g in enumerate(gaps):
            for oi, o in enumerate(offs):
                sel = sorted((r for r in rows if r["robot"] == kind and r["gap"] == g and r["far_offset"] == o),
                             key=lambda r: r["far_yaw"])
                if not sel:
                    continue
                dx = 0.4 * (gi * len(offs) + oi - (len(gaps) * len(offs) - 1) / 2)  # apart where lines coincide
                x = [r["far_yaw"] + dx for r in sel]
                lab = f"gap {g:g}, offset {o:g}"
                kw = dict(color=colors.get(g, "k"), linestyle=styles.get(o, ":"), marker="o", label=lab)
                axes[0, col].plot(x, [100 * r["success_rate"] for r in sel], **kw)
                med = [r["median_to_cross"] if r["median_to_cross"] is not None else np.nan for r in sel]
                axes[1, col].plot(x, med, **kw)
                few = [(xi, m) for xi, m, r in zip(x, med, sel) if 0 < r["crossed"] < 10]
                if few:  # a median of fewer than 10 crossed runs: drawn hollow
                    axes[1, col].plot(*zip(*few), linestyle="none", marker="o", markersize=9,
                                      markerfacecolor="white", markeredgecolor=colors.get(g, "k"))
        n = max((r["runs"] for r in rows if r["robot"] == kind), default=0)
        axes[0, col].set_title(f"{names.get(kind, kind)} ({n} seeds a point)")
        axes[0, col].set_ylabel("success rate (%), crossed under 100 robots")
        axes[0, col].set_ylim(-5, 105)
        axes[1, col].set_ylabel("robots to cross (median of crossed runs;\nhollow: under 10 crossed)")
        axes[1, col].set_xlabel("far ledge turned (degrees)")
        axes[1, col].set_yscale("log")
        axes[1, col].set_ylim(2, ROBOTS * 1.1)
        axes[1, col].set_yticks([2, 5, 10, 20, 50, 100], ["2", "5", "10", "20", "50", "100"])
        for ax in axes[:, col]:
            ax.set_xticks(YAWS)
            ax.grid(alpha=0.3)
        axes[0, col].legend(fontsize=8, loc="lower right")
    fig.suptitle(f"Bridge with a misaligned far ledge (F = {FBJ[0]:g}, B = {FBJ[1]:g}, J = {FBJ[2]})")
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _seeds(text: str) -> range:
    try:
        n = int(text)
    except ValueError:
        raise StudyError(f"--seeds must be a whole number, got {text!r}") from None
    if not 1 <= n <= 1000:
        raise StudyError(f"--seeds must be 1 to 1000, got {n}")
    return range(n)


def main(argv=None) -> int:
    """The command: ``run`` (a grid into an archive), ``pack`` (archives into one), ``figure``."""
    p = Parser(prog="misaligned_study", description=__doc__.split("\n")[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run", help="run the grid's missing runs, packing the archive after each")
    r.add_argument("--robot", choices=ROBOT_KINDS + ("both",), default="both")
    r.add_argument("--seeds", default="20", help="seeds 0..N-1 (default 20)")
    r.add_argument("--out", required=True, help="the archive (.jsonl.gz)")
    r.add_argument("--until", type=float, default=None, help="start no run after this time.time()")
    k = sub.add_parser("pack", help="pack archives into one")
    k.add_argument("dest")
    k.add_argument("src", nargs="+")
    f = sub.add_parser("figure", help="draw the figure of archives")
    f.add_argument("src", nargs="+")
    f.add_argument("png")
    a = p.parse_args(argv)
    from .archive import load, pack

    try:
        if a.cmd == "run":
            if not a.out.endswith(".jsonl.gz"):
                raise StudyError(f"--out must end in .jsonl.gz, got {a.out!r}")
            kinds = ROBOT_KINDS if a.robot == "both" else (a.robot,)
            study(a.out, kinds, _seeds(a.seeds), log=lambda m: print(m, flush=True), deadline=a.until)
        elif a.cmd == "pack":
            print(pack(load(*a.src), a.dest), "records")
        else:
            figure(load(*a.src), a.png)
    except (StudyError, OSError, ValueError) as e:
        print(f"misaligned_study: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
