"""Grids of runs: ``RunSpec`` (one run, with its stable ``run_id``), ``grid`` and the paper's presets.

A grid is a bundled scenario x every combination of its axes x seeds,
expanded into ``RunSpec`` objects ordered seed-major. An axis is any of
F, B, J, the gap, the robot budget, the active robots and their load, the
bond strength, the robot kind, a model reading, or ``[environment]`` keys;
each spec's ``run_id`` is a short hash of what it names, and a field left
at the paper's value stays out of the hash, so ids made before an axis
existed still hold. ``experiments.sweep`` runs the specs. Imports neither
PyBullet nor numpy.
"""
from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass
from itertools import product
from typing import Iterable

PARAM_KEYS = ("F", "B", "J", "gap")
TABLE1_ROWS = ((5.0, 3.0, 5), (10.0, 3.0, 5), (25.0, 3.0, 5), (10.0, 3.0, 2), (10.0, 3.0, 10),
               (10.0, 1.5, 5), (10.0, 6.0, 5))   # (F, B, J): the paper's Table 1, in its order
TABLE1_GAPS = (20.0, 25.0, 30.0)
PAPER_F = (1.0, 2.5, 5.0, 10.0, 25.0)
#: The paper's robot: a spec names it as None (``core.robots``; ``core.registry.ROBOTS``' first bundled kind).
FIREANT3D = "fireant3d"
#: The most runs one grid may expand to (beyond, the spec list alone would not fit in memory).
MAX_RUNS = 1_000_000


@dataclass(frozen=True)
class RunSpec:
    """One run: a bundled scenario, its robot budget, parameters and seed (lengths in sphere radii)."""

    scenario: str
    robots: int
    seed: int
    F: float
    B: float
    J: int
    gap: float | None = None
    model: tuple = ()   # the readings that differ from config.RECORD_BASE, ((name, value), ...) sorted
    active: int | None = None  # robots climbing at once (``--active K``); None: the paper's loop
    bond_strength: float | None = None  # bonds break above this stress (weights); None: unbreakable, the paper's
    active_load: str | None = None  # with ``active``: the climbers' load (``Scenario.active_load``); None: its default
    robot: str | None = None  # the robot kind (``core.robots``; ``--robot``); None: FireAnt3D, the paper's
    environment: tuple = ()  # [environment] keys set for this run, ((key, value), ...) sorted; (): the file's

    @property
    def run_id(self) -> str:
        """12 hex digits of SHA-1 over the canonical JSON of the spec (stable across processes and versions)."""
        return run_id(asdict(self))

    def params(self) -> dict:
        """The parameters ``F``, ``B``, ``J`` and ``gap`` (None unless a bridge)."""
        return {k: getattr(self, k) for k in PARAM_KEYS}


def run_id(fields: dict) -> str:
    """The run id of a spec's fields (a ``RunSpec`` as a dict, or a record): see ``RunSpec.run_id``."""
    canon = {"scenario": fields["scenario"], "robots": int(fields["robots"]), "seed": int(fields["seed"]),
             "F": float(fields["F"]), "B": float(fields["B"]), "J": int(fields["J"]),
             "gap": None if fields.get("gap") is None else float(fields["gap"])}
    model = dict(fields.get("model") or ())
    if model:  # runs under config.RECORD_BASE keep the ids they always had
        canon["model"] = model
    if fields.get("active") is not None:  # and so do the paper's one-at-a-time runs
        canon["active"] = int(fields["active"])
    for key, kind in (("bond_strength", float), ("active_load", str)):  # and runs with the paper's bonds
        if fields.get(key) is not None:
            canon[key] = kind(fields[key])
    if fields.get("robot") not in (None, FIREANT3D):  # and FireAnt3D's runs, by either name
        canon["robot"] = str(fields["robot"])
    env = dict(fields.get("environment") or ())
    if env:  # and runs in the scenario file's own environment
        canon["environment"] = env
    text = json.dumps(canon, sort_keys=True, separators=(",", ":"))
    return hashlib.sha1(text.encode()).hexdigest()[:12]


def _as_list(v) -> list:
    if v is None:
        return [None]
    return list(v) if isinstance(v, (list, tuple)) else [v]


def grid(scenario: str, seeds: int | Iterable[int], robots: int | None = None, F=None, B=None, J=None,
         gap=None, scale: float = 1.0, model: dict | None = None, active=None, bond_strength=None,
         active_load=None, robot=None, environment=None) -> list[RunSpec]:
    """The specs of one grid cell family, ordered seed-major (every cell's seed 0 first).

    Args:
        scenario: a bundled scenario name (``config.registry()``).
        seeds: a count (seeds 0 .. seeds-1) or explicit seeds (>= 0).
        robots: robot budget (None: the scenario file's).
        F, B, J, gap: a value, a list of values, or None for the scenario file's value.
        scale: multiplies every F (the scale-of-F study); 1 for the paper's F.
        model: readings of the paper (``config.Model`` fields) for every run; None for the defaults.
        active: robots climbing at once (``--active K``): a value, a list, or None for the paper's loop.
        bond_strength: the stress above which a bond breaks, in weights: a value, a list, or None
            (unbreakable, the paper's bonds).
        active_load: with ``active``, what the climbers load (``Scenario.active_load``): a value, a
            list, or None for the scenario's.
        robot: the robot kind (``core.robots``: ``fireant3d``, ``cube``): a value, a list, or None for
            the scenario file's; a spec names FireAnt3D as None, so its runs keep their ids.
        environment: ``[environment]`` keys for every run (a dict, such as ``{"far_yaw": 15.0}``),
            a list of such dicts (an axis), or None for the scenario file's; the gap is ``gap``.

    Raises:
        ScenarioError: (a ValueError) naming a bad scenario or value, or what a robot does not take.
    """
    from ..core.checks import brief
    from ..core.config import MAX_SEED, ScenarioError, get
    from ..core.registry import ROBOTS

    base = get(scenario)
    if not (isinstance(scale, (int, float)) and scale > 0 and scale < float("inf")):
        raise ScenarioError(f"scale must be a finite number > 0, got {brief(scale)}")
    if isinstance(seeds, int):
        if seeds < 0:
            raise ScenarioError(f"seeds must be >= 0, got {seeds}")
        seeds = range(seeds)
    if isinstance(seeds, range):  # checked before it is expanded
        if len(seeds) > MAX_RUNS:
            raise ScenarioError(f"at most {MAX_RUNS} seeds, got {len(seeds)}")
        if len(seeds) and (min(seeds[0], seeds[-1]) < 0 or max(seeds[0], seeds[-1]) > MAX_SEED):
            raise ScenarioError(f"seeds must lie in [0, 2**63-1], got {seeds[0]} .. {seeds[-1]}")
    seeds = list(seeds)
    if any(isinstance(s, bool) or not isinstance(s, int) or s < 0 or s > MAX_SEED for s in seeds):
        raise ScenarioError(f"seeds must be integers in [0, 2**63-1], got {brief(seeds)}")
    if gap is not None and base.structure != "bridge":
        raise ScenarioError(f"gap applies to a bridge only, not a {base.structure}")
    envs = [dict(e or {}) for e in _as_list(environment)]
    if any("gap" in e for e in envs):
        raise ScenarioError("give a bridge's gap with gap (--gap), not as an environment key")
    cells = []
    for f, b, j, g, k, s, ld, r, e in product(_as_list(F), _as_list(B), _as_list(J), _as_list(gap),
                                              _as_list(active), _as_list(bond_strength), _as_list(active_load),
                                              _as_list(robot), envs):
        if f is not None or scale != 1.0:
            f = (base.params.F if f is None else f) * scale
        sc = base.with_overrides(robots=robots, F=f, B=b, J=j, gap=g, model=model or {}, active=k,
                                 bond_strength=s, active_load=ld, robot=r, environment=e)  # validates
        ROBOTS.get(sc.robot).validate(sc)   # what the robot does not take (the cube: active, bond strength)
        cells.append((sc, ld, tuple(sorted(e.items()))))
    if len(seeds) * len(cells) > MAX_RUNS:
        raise ScenarioError(f"a grid of at most {MAX_RUNS} runs, got {len(seeds) * len(cells)}")
    specs = []
    for s in seeds:
        for sc, ld, e in cells:
            specs.append(RunSpec(scenario, sc.robots, s, sc.params.F, sc.params.B, sc.params.J,
                                 sc.environment.gap if sc.structure == "bridge" else None,
                                 tuple(sorted(sc.model.recorded(sc.structure == "bridge").items())), sc.active,
                                 sc.params.bond_strength, ld, None if sc.robot == FIREANT3D else sc.robot, e))
    return specs


def preset(name: str, seeds: int | Iterable[int], scale: float = 1.0, robots: int | None = None,
           model: dict | None = None, active=None, robot=None) -> list[RunSpec]:
    """The paper's matrix cells (``paper/experiments.md``) by name; see ``PRESETS``."""
    from ..core.config import ScenarioError

    if name not in PRESETS:
        raise ScenarioError(f"unknown preset {name!r}; choose one of {', '.join(PRESETS)}")
    specs = []
    for kw in PRESETS[name]:
        specs += grid(seeds=seeds, scale=scale, robots=robots, model=model, active=active, robot=robot, **kw)
    return _seed_major(specs)


def _seed_major(specs: list[RunSpec]) -> list[RunSpec]:
    order = {}
    for s in specs:
        order.setdefault(s.run_id, s)
    return sorted(order.values(), key=lambda s: s.seed)  # stable: cell order kept within a seed


class _Presets(dict):
    """Preset name -> list of ``grid`` keyword sets (fresh dicts on every lookup)."""

    def __getitem__(self, name):
        return [dict(kw) for kw in dict.__getitem__(self, name)]


def _structure_presets(s: str) -> dict:
    return {f"{s}-F": [dict(scenario=s, F=list(PAPER_F), B=3.0, J=5)],
            f"{s}-B": [dict(scenario=s, F=[2.5, 5.0], B=[1.5, 3.0, 6.0, 10.0], J=5)],
            f"{s}-J": [dict(scenario=s, F=[2.5, 5.0], B=3.0, J=[1, 2, 5, 1000])]}


PRESETS = _Presets()
for _s in ("tower", "chain", "cantilever"):
    PRESETS.update(_structure_presets(_s))
PRESETS["table1"] = [dict(scenario="bridge", F=f, B=b, J=j, gap=list(TABLE1_GAPS)) for f, b, j in TABLE1_ROWS]
PRESETS["table1-F"] = PRESETS["table1"][:3]
PRESETS["table1-BJ"] = PRESETS["table1"][3:]
