"""Sweeps: grids of runs executed serially, in local processes or on a Dask cluster.

A grid (``experiments.grid``, whose names this module hands on) is a
scenario x its axes x seeds, expanded into ``RunSpec`` objects, each with a
stable ``run_id``. ``run_one`` runs one spec (in whatever process the executor
chose) and returns one tidy, flat record (Mesa's batchrunner style):
identifiers and parameters, every summary metric, the growth lists and the
final sphere centers (a lattice module's: its module centers). A run that
raises returns a record with ``error`` set; it never takes other runs down.

Every executor (``experiments.executors``) is a ``concurrent.futures.Executor``
and goes through the same ``execute`` loop: ``SerialExecutor`` (in this
process), ``local_executor(n)`` (spawned worker processes that never outlive
the driver) or ``dask_executor(client)`` (``client.get_executor()``, whose
futures are ``concurrent.futures`` ones). Records are written by the driver,
one file per run (``experiments.records``: ``records/<run_id>.json``, never
replaced once written), so a rerun skips what is done and ``collect`` reads
them all. A record that does not parse is not done: a rerun reports it and
runs it again.

This module imports neither PyBullet nor numpy at import time; ``run_one``
imports the build loop inside the worker. It holds no analysis (see
``experiments.analysis``).
"""
from __future__ import annotations

import concurrent.futures as cf
import os
import sys
import time
from dataclasses import dataclass
from typing import Callable

from .executors import SerialExecutor, dask_executor, limit_threads, local_executor
from .grid import (  # noqa: F401
    FIREANT3D,
    MAX_RUNS,
    PAPER_F,
    PARAM_KEYS,
    PRESETS,
    TABLE1_GAPS,
    TABLE1_ROWS,
    RunSpec,
    grid,
    preset,
    run_id,
)
from .records import RecordStore, SweepFolderError, collect

__all__ = ["PRESETS", "RecordStore", "RunSpec", "SerialExecutor", "SweepFolderError", "SweepReport", "collect",
           "dask_executor", "execute", "grid", "limit_threads", "local_executor", "preset", "progress_bar",
           "run_id", "run_one", "warm_up"]


def warm_up(pause_s: float = 0.0) -> int:
    """Import the build loop (and PyBullet) in a worker so that timed work excludes imports; the worker's pid."""
    limit_threads()
    from ..sim import build  # noqa: F401

    time.sleep(pause_s)
    return os.getpid()




# -- running one spec ---------------------------------------------------------------------------------------

def run_one(spec: RunSpec) -> dict:
    """Run one spec and return its flat record; an exception becomes the record's ``error``.

    The record: ``run_id, scenario, structure, seed, robots`` (the budget),
    ``F, B, J, gap``, the summary's metrics (``n_robots`` = robots added,
    ``joined``, ``peak_stress``, ``max_sensed_force``, ``metric`` (its name)
    and ``value``, the metric again under its own name, ``crossed`` and
    ``robots_to_cross``, ``stop_<reason>`` counts, ``sim_steps``,
    ``wall_s``, ``version``), ``growth`` (lists ``n``, ``value``,
    ``peak_stress`` per robot added) and ``spheres`` (the final structure's
    sphere centers, ``[[x, y, z], ...]`` rounded to 0.01 sphere radii), and
    ``error`` (None, or the exception's one-line message); ``model`` (the
    readings that differ from ``config.RECORD_BASE``) when there are any; with ``active``:
    ``active``, ``sim_time`` (tau), ``waits`` and ``growth["t"]`` (each join's sim time); with
    ``bond_strength``: it, ``bonds_broken``, ``collapses``, ``robots_lost`` and
    ``fall_penetration``; always ``max_bond_stress`` (the final structure's, weights),
    ``min_center_distance`` (its closest sphere centers of two robots, radii) and ``cpu_s``.

    Another robot than FireAnt3D (``robot``, e.g. ``cube``): the record has ``robot`` and the same
    fields from its result's summary, rows and structure, except those that do not apply: no
    ``sim_steps`` (a lattice build is planned without an engine) and no ``spheres``; instead
    ``centers`` (the modules' centers, ``[[x, y, z], ...]`` to 0.01 radii), ``pivots`` (the run's
    steps) and ``lattice`` (the module's readings, ``core.lattice_build.LatticeParams``);
    ``min_center_distance`` is then the closest two module centers (radii).
    """
    limit_threads()
    rec = {"run_id": spec.run_id, "scenario": spec.scenario, "seed": spec.seed, "robots": spec.robots,
           **spec.params()}
    if spec.model:
        rec["model"] = dict(spec.model)
    if spec.environment:
        rec["environment"] = dict(spec.environment)
    for key in ("active", "bond_strength", "active_load", "robot"):
        if getattr(spec, key) is not None:
            rec[key] = getattr(spec, key)
    t0 = time.perf_counter()
    try:
        from ..core.config import RECORD_BASE, get
        from ..sim import build

        # every reading set: a record means what it meant when it was written, whatever the defaults are now
        sc = get(spec.scenario).with_overrides(robots=spec.robots, seed=spec.seed, F=spec.F,
                                               B=spec.B, J=spec.J, gap=spec.gap,
                                               model={**RECORD_BASE, **dict(spec.model)},
                                               active=spec.active, bond_strength=spec.bond_strength,
                                               active_load=spec.active_load, robot=spec.robot,
                                               environment=dict(spec.environment))
        c0 = time.process_time()
        res = build.run(sc)
        rec.update(_metrics(res))
        rec["cpu_s"] = round(time.process_time() - c0, 3)
        rec["error"] = None
    except Exception as e:  # one failing run must not lose the others
        msg = " ".join(str(e).split()) or "(no message)"
        rec.update({"structure": None, "wall_s": round(time.perf_counter() - t0, 3),
                    "error": f"{type(e).__name__}: {msg}"})
    return rec


def _final_checks(res, module: bool = False) -> dict:
    """The final structure's largest bond stress (weights) and its closest sphere centers of two robots (radii).

    ``module``: a lattice module's run, whose closest centers are of two modules.
    """
    import numpy as np
    from scipy.spatial import cKDTree

    from ..core.output import structure_json

    bonds = (res.structure() if module else structure_json(res))["bonds"]
    out = {"max_bond_stress": max([b["stress"] for b in bonds] or [0.0]), "min_center_distance": None}
    sp, per = (res.centers, 1) if module else (res.structure.spheres.reshape(-1, 3), 3)
    if len(sp) > per:  # a sphere's nearest other robot's sphere is among its per + 1 nearest (it has per - 1 siblings)
        d, j = cKDTree(sp).query(sp, k=per + 1)
        other = (j // per) != (np.arange(len(sp)) // per)[:, None]
        out["min_center_distance"] = float(d[other].min())
    return out


def _metrics(res) -> dict:
    s = res.summary()
    metric = res.scenario.metric
    module = res.scenario.robot != FIREANT3D   # a lattice module's run: core.lattice_build.LatticeResult
    out = {"structure": s["structure"], "n_robots": s["robots"], "joined": s["joined"],
           "peak_stress": s["peak_stress"], "max_sensed_force": s["max_sensed_force"],
           "metric": metric, "value": s[metric], metric: s[metric],
           "crossed": s.get("crossed"), "robots_to_cross": s.get("robots_to_cross")}
    for reason, count in s["stop_reasons"].items():
        out[f"stop_{reason}"] = count
    out.update({"pivots": s["pivots"]} if module else {"sim_steps": s["sim_steps"]})
    out.update({"wall_s": s["wall_s"], "version": s["version"]})
    if module:
        out["lattice"] = s["lattice"]
    if "active" in s:
        out.update({"sim_time": s["sim_time"], "waits": s["waits"]})
    if "bond_strength" in s:
        out.update({k: s[k] for k in ("bonds_broken", "collapses", "robots_lost", "fall_penetration")})
    out.update(_final_checks(res, module))
    out["growth"] = {"n": [r["n"] for r in res.rows], "value": [r[metric] for r in res.rows],
                     "peak_stress": [r["peak_stress"] for r in res.rows]}
    if "active" in s:  # the sim time of each join (tau)
        out["growth"]["t"] = [r["t"] for r in res.rows]
    sp = res.centers if module else res.structure.spheres.reshape(-1, 3)
    out["centers" if module else "spheres"] = [[round(float(c), 2) for c in p] for p in sp]
    return out


# -- the one execution loop ---------------------------------------------------------------------------------

@dataclass
class SweepReport:
    """How a sweep went: runs asked for, skipped (recorded before), ran, raised, lost, corrupt; seconds."""

    total: int = 0
    skipped: int = 0
    ran: int = 0
    errors: int = 0          # runs whose simulation raised (recorded with their error)
    lost: int = 0            # tasks the executor lost (worker died): not recorded, retried on a rerun
    corrupt: list = None     # run ids whose record file was no whole record: run again, the file replaced
    wall_s: float = 0.0

    def __post_init__(self):
        if self.corrupt is None:
            self.corrupt = []


def execute(specs: list[RunSpec], executor: cf.Executor, store: RecordStore, task: Callable = run_one,
            progress: Callable[[SweepReport], None] | None = None, retry_errors: bool = False,
            window: int | None = None) -> SweepReport:
    """Run every spec not yet recorded in ``store`` on ``executor``; write each record as it finishes.

    At most ``window`` tasks are in flight (default: 1 for ``SerialExecutor``,
    twice the workers otherwise), so records land on disk as runs finish and
    an interrupted sweep loses only the runs in flight. ``task`` is
    ``run_one`` unless a test substitutes its own (it must be picklable for
    process and Dask executors).
    """
    t0 = time.perf_counter()
    records, corrupt = store.scan()
    done = set(records)
    redo = {rid for rid, r in records.items() if r.get("error")} if retry_errors else set()
    todo, seen = [], set()
    for s in specs:
        rid = s.run_id
        if rid in seen or (rid in done and rid not in redo):
            continue
        seen.add(rid)
        todo.append(s)
    total = len({s.run_id for s in specs})
    rep = SweepReport(total=total, skipped=total - len(todo), corrupt=sorted(set(corrupt) & seen))
    bad = set(rep.corrupt)
    window = window or _window(executor)
    pending: dict[cf.Future, RunSpec] = {}
    queue = iter(todo)

    def handle(fut: cf.Future) -> None:
        spec = pending.pop(fut)
        try:
            rec = fut.result()
        except Exception:  # the executor lost the task (a worker died): unrecorded, a rerun retries it
            rep.lost += 1
        else:
            store.write(rec, replace_error=spec.run_id in redo, replace=spec.run_id in bad)
            rep.ran += 1
            rep.errors += bool(rec.get("error"))
        rep.wall_s = time.perf_counter() - t0
        if progress is not None:
            progress(rep)

    try:
        while True:
            while len(pending) < window:
                spec = next(queue, None)
                if spec is None:
                    break
                fut = executor.submit(task, spec)
                pending[fut] = spec
                if fut.done():  # a serial executor finished it already
                    handle(fut)
            if not pending:
                break
            finished, _ = cf.wait(list(pending), return_when=cf.FIRST_COMPLETED)
            for fut in finished:
                handle(fut)
    except KeyboardInterrupt:
        terminate = getattr(executor, "terminate", None)
        if terminate is not None:  # the runs in flight are lost anyway: stop them now (it fails their futures)
            terminate()
        else:
            for fut in pending:
                fut.cancel()
        raise
    rep.wall_s = time.perf_counter() - t0
    return rep


def _window(executor: cf.Executor) -> int:
    if isinstance(executor, SerialExecutor):
        return 1
    workers = getattr(executor, "_max_workers", None)
    client = getattr(executor, "_client", None)
    if workers is None and client is not None:
        workers = sum(client.nthreads().values())
    return 2 * max(1, workers or 8)


def progress_bar(quiet: bool = False, stream=None) -> Callable[[SweepReport], None] | None:
    """A progress bar over the runs to do (tqdm, on stderr), or None when quiet or not a terminal.

    The bar appears with the first finished run (``execute`` reports then)
    and closes with the last.
    """
    stream = stream or sys.stderr
    if quiet or not stream.isatty():
        return None
    from tqdm import tqdm

    bar = None

    def show(rep: SweepReport) -> None:
        nonlocal bar
        if bar is None:
            bar = tqdm(total=rep.total - rep.skipped, unit="run", file=stream, dynamic_ncols=True)
        bar.set_postfix({"already done": rep.skipped, "errors": rep.errors}, refresh=False)
        bar.update(rep.ran + rep.lost - bar.n)
        if bar.n >= bar.total:
            bar.close()
    return show
