"""Writing a run's outputs: ``summary.json``, ``growth.csv``, ``structure.json``.

Each file is written atomically (``core.atomic``), the summary last, so an
interrupted run never leaves a half-written file and a summary marks a
complete run. All three are written in full beside an older run's before
any is renamed, so a disk that fills up leaves the older run as it was.
The layout is the output contract of ``docs/outputs.md``.
"""
from __future__ import annotations

import csv
import io
import json
import os
from pathlib import Path

import numpy as np

from .atomic import AtomicFile

#: Still-image formats a run writes (``--snapshot``), by extension.
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")
GROWTH_COLUMNS = ("n", "{metric}", "peak_stress", "max_sensed_force", "max_recruit", "stop_reason",
                  "flips", "sim_steps", "wall_s")


def growth_csv(result) -> str:
    """The ``growth.csv`` text: one row per robot, the columns of ``GROWTH_COLUMNS``."""
    cols = [c.format(metric=result.scenario.metric) for c in GROWTH_COLUMNS]
    if getattr(result, "active", None) is not None:  # with --active: the join's sim time
        cols.append("t")
    if result.scenario.params.bond_strength is not None:
        cols.insert(cols.index("max_recruit") + 1, "bonds_broken")  # cumulative, with breakable bonds only
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols, lineterminator="\n", extrasaction="ignore")
    w.writeheader()
    for row in result.rows:
        w.writerow(row)
    return buf.getvalue()


def structure_json(result) -> dict:
    """The ``structure.json`` data: the structure with each robot's and bond's results."""
    st = result.structure
    n = st.n_robots
    extra_r = {"stop_reason": [r["stop_reason"] for r in result.robot_info]}
    extra_b = {}
    if result.fem is not None and n:
        extra_r["sensed_force"] = [round(float(x), 6) for x in result.fem.sensed_force]
        extra_b["stress"] = [round(float(x), 6) for x in result.fem.bond_stress]
    if result.zones is not None and n:
        extra_r["recruit"] = [int(x) for x in np.max(result.zones, axis=1)]
        extra_r["zones"] = [[int(v) for v in z] for z in result.zones]
    return st.to_dict(robot_extra=extra_r, bond_extra=extra_b or None)


def write(result, out_dir: Path) -> list[Path]:
    """Write the files of a run into ``out_dir`` (which must exist), the summary last.

    FireAnt3D's run gives three files; a run of another robot that has ``files()`` (name -> text,
    ``core.lattice_build.LatticeResult``'s) gives its own, written the same way.
    """
    out_dir = Path(out_dir)
    if hasattr(result, "files"):
        files = result.files()
    else:
        files = {
            "summary.json": json.dumps(result.summary(), indent=1, sort_keys=False) + "\n",
            "growth.csv": growth_csv(result),
            "structure.json": json.dumps(structure_json(result)) + "\n",
        }
    order = [n for n in files if n != "summary.json"] + ["summary.json"]
    # every file is written in full (and synced) beside the old run before any is renamed: a full disk
    # leaves an older run in the folder as it was
    temps = []
    try:
        for name in order:
            temps.append(AtomicFile(out_dir / name))
            with open(temps[-1].tmp, "wb") as f:
                f.write(files[name].encode())
                f.flush()
                os.fsync(f.fileno())
    except BaseException:
        for t in temps:
            t.discard()
        raise
    # the summary last: its presence marks a complete run, so an older run's summary goes
    # first (a kill mid-way must not leave it beside this run's growth.csv)
    try:
        (out_dir / "summary.json").unlink()
    except FileNotFoundError:
        pass
    except BaseException:
        for t in temps:
            t.discard()
        raise
    try:
        for t in temps:
            t.commit()
    finally:
        for t in temps:
            t.discard()  # nothing left of one that failed (a committed one is gone already)
    return [out_dir / n for n in order]
