"""The Python API: load a scenario, run it, sweep it, plug in your own rules.

    import rb_bullet as rb

    sc = rb.load("tower", robots=40, F=10)    # a name, a TOML file's path
    result = rb.run(sc, out="runs/t40")       # files only when out is given
    print(result.summary()["height"], len(result.rows))

    @rb.recruitment_rule("linear")            # force (F's unit) -> value
    def linear(force, F, B, J):
        return np.minimum(np.floor(np.maximum(force / F, 0.0)), J).astype(np.int64)

    records = rb.sweep("tower", seeds=3, robots=40, F=[5, 10],
                       model={"recruit_rule": ["paper", "linear"]})
    frame = rb.records_frame(records)         # pandas, where installed

Everything here is also reachable from the modules it delegates to
(``core.config``, ``sim.build``, ``core.output``, ``experiments.sweep``);
these are the names that stay.
"""
from __future__ import annotations

from itertools import product
from pathlib import Path
from typing import Any, Callable, Iterable

from .core.config import GaitParams, Model, Params, Scenario, ScenarioError, get
from .core.config import load as load_file
from .core.layout import StructureKind
from .core.registry import POLICIES, RECRUITMENT_RULES, STRUCTURE_KINDS

__all__ = ["GaitParams", "Model", "Params", "Scenario", "ScenarioError", "StructureKind", "climbing_policy", "load",
           "recruitment_rule", "records_frame", "run", "structure_kind", "sweep"]


def load(source: str | Path | Scenario, **overrides: Any) -> Scenario:
    """A scenario: a bundled one by name, a scenario file by path, or a ``Scenario`` as it is.

    Args:
        source: ``"tower"``, ``"chain"``, ... (``core.config.registry()``), a path to a TOML
            scenario file, or a ``Scenario``.
        **overrides: ``Scenario.with_overrides`` fields: ``robots``, ``seed``, ``F``, ``B``,
            ``J``, ``bond_strength``, ``gap`` (a bridge's), ``active``, ``model`` (a dict of
            readings, ``Model``'s fields).

    Raises:
        ScenarioError: an unknown name, a file that cannot be read, or a bad value (the message
            names it).
    """
    if isinstance(source, Scenario):
        sc = source
    elif isinstance(source, Path) or (isinstance(source, str) and source.endswith(".toml")):
        sc = load_file(source)
    else:
        sc = get(source)
    return sc.with_overrides(**overrides) if overrides else sc


def run(scenario: str | Path | Scenario, *, out: str | Path | None = None, video: str | Path | None = None,
        snapshot: str | Path | None = None, gait: GaitParams | None = None,
        on_join: Callable | None = None, progress: Callable | None = None, **overrides: Any):
    """Run a scenario to its end; write its files only when asked.

    Args:
        scenario: what ``load`` takes (``overrides`` as there).
        out: a folder for ``summary.json``, ``growth.csv`` and ``structure.json`` (created, with
            its parents); None writes nothing.
        video: an MP4 of the build (H.264); snapshot: a PNG of the end.
        gait: the flip choice's parameters (default: the scenario's model).
        on_join: called as ``on_join(result)`` after each robot joins.
        progress: called as ``progress(done, total)`` after each robot.

    Returns:
        The run's ``BuildResult``: ``structure`` (the joined robots and bonds), ``rows`` (one
        growth row per robot), ``summary()`` (what ``summary.json`` holds).
    """
    from .core import output
    from .sim import build

    sc = load(scenario, **overrides)
    rec = None
    if video is not None or snapshot is not None:
        from .media.recording import BuildRecorder

        rec = BuildRecorder(video=None if video is None else Path(video),
                            snapshot=None if snapshot is None else Path(snapshot), scenario=sc)

    def on_robot(res, world):
        if rec is not None:
            rec.on_robot(res, world)
        if on_join is not None:
            on_join(res)

    hooks = {} if rec is None else {"on_flip": rec.on_flip, "on_end": rec.on_end, "on_fall": rec.on_fall}
    try:
        res = build.run(sc, gait=gait, on_robot=on_robot, progress=progress, visual=rec is not None, **hooks)
    except BaseException:
        if rec is not None:
            rec.abort()
        raise
    if out is not None:
        folder = Path(out)
        folder.mkdir(parents=True, exist_ok=True)
        output.write(res, folder)
    if rec is not None:
        errors = rec.finish()[1]
        if errors:
            raise RuntimeError(errors[0])
    return res


def sweep(scenario: str, *, seeds: int | Iterable[int] = 10, workers: int = 1, out: str | Path | None = None,
          robots: int | None = None, F=None, B=None, J=None, gap=None, active=None, bond_strength=None,
          active_load=None, robot=None, environment=None, model: dict | None = None,
          progress: Callable | None = None) -> list[dict]:
    """Run a grid of a bundled scenario's runs; one tidy record per run.

    Each of ``F``, ``B``, ``J``, ``gap``, ``robots``, ``active``, ``bond_strength`` (weights; None:
    unbreakable), ``active_load`` and ``robot`` (the robot kind: ``"fireant3d"``, ``"cube"``;
    ``core.robots``) is a value, a list of values (an axis) or None (the scenario's); ``model`` maps a
    reading to a value or a list of values (``{"recruit_rule": ["paper", "linear"]}``);
    ``environment`` is a dict of ``[environment]`` keys (``{"far_yaw": 15.0}``) or a list of such
    dicts (an axis). The grid is every combination, each run ``seeds`` times (a count: seeds
    0 .. n-1, or the seeds themselves).

    Args:
        scenario: a bundled scenario's name.
        workers: processes (1: in this one, where readings registered from Python are known; in
            other processes only the bundled ones and those registered on import are).
        out: a sweep folder: each run's record is kept there, and a rerun skips what is recorded;
            None keeps them in memory only.
        progress: called with each ``SweepReport`` as runs finish.

    Returns:
        The records (dicts: ``run_id``, ``scenario``, ``seed``, the parameters and readings, every
        summary figure, the growth lists), in the grid's order.
    """
    import tempfile

    from .experiments import sweep as sw

    readings = {k: v if isinstance(v, (list, tuple)) else [v] for k, v in (model or {}).items()}
    budgets = robots if isinstance(robots, (list, tuple)) else [robots]
    specs = []
    for values, n in product(product(*readings.values()), budgets):
        specs += sw.grid(scenario, seeds, robots=n, F=F, B=B, J=J, gap=gap, active=active,
                         bond_strength=bond_strength, active_load=active_load, robot=robot,
                         environment=environment, model=dict(zip(readings, values)))
    specs = list(dict.fromkeys(specs))      # the same run named twice is run once
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp) if out is None else Path(out)
        store = sw.RecordStore(root)
        executor = sw.SerialExecutor() if workers == 1 else sw.local_executor(workers)
        try:
            sw.execute(specs, executor, store, progress=progress)
        finally:
            executor.shutdown()
        done = {r["run_id"]: r for r in sw.collect(root)}
    return [done[s.run_id] for s in specs if s.run_id in done]


def records_frame(records: list[dict]):
    """Sweep records as a pandas DataFrame (one row per run; the growth lists as list cells).

    Raises:
        ImportError: pandas is not installed (``pip install pandas``).
    """
    import pandas as pd

    return pd.DataFrame.from_records(records)


def climbing_policy(name: str, fn: Callable | None = None, *, replace: bool = False):
    """Register a climbing policy (``core.registry.POLICIES``) as ``name``; a decorator without ``fn``.

    A policy is ``choose(pose, bonded, obs, goal, params, best_so_far, last_pivot, visited) ->
    (flip | None, reason | None)``: the next ``core.flips.Flip`` of a robot at ``pose`` bonded by
    the spheres ``bonded``, or why it stops (``"reversal"``, ``"stuck"``). ``core.policy`` has
    the bundled ones and the helpers they use (``candidates``, ``stop_or_go``). Use it with
    ``model={"policy": name}``, ``[model] policy = "name"`` or ``--model policy=name``.
    """
    return POLICIES.register(name, fn, replace=replace)


def recruitment_rule(name: str, fn: Callable | None = None, *, replace: bool = False):
    """Register a recruitment rule (``core.registry.RECRUITMENT_RULES``) as ``name``; a decorator without ``fn``.

    A rule is ``rule(sensed_force, F, B, J) -> recruit values``: ``sensed_force`` an (n,) array in
    F's unit (``Model.force_unit``), the values (n,) integers in ``[0, J]`` (checked). Use it with
    ``model={"recruit_rule": name}``, ``[model] recruit_rule = "name"`` or ``--model recruit_rule=name``.
    """
    return RECRUITMENT_RULES.register(name, fn, replace=replace)


def structure_kind(name: str, kind=None, *, replace: bool = False):
    """Register a structure kind (a ``core.layout.StructureKind``) as ``name``.

    A scenario then names it as ``[scenario] structure = "name"`` (or ``Scenario(structure=name,
    ...)``): its environment kind, goals, spawn rule and metric are the kind's. Without ``kind``,
    a decorator for a function that returns one.
    """
    if kind is None:
        return lambda make: STRUCTURE_KINDS.register(name, make(), replace=replace)
    return STRUCTURE_KINDS.register(name, kind, replace=replace)

