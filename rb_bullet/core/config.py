"""Configuration: frozen, validated dataclasses for a scenario (loaded from TOML) and the gait.

A scenario file has the sections ``[scenario]``, ``[params]``,
``[environment]``, ``[goal]``, ``[spawn]`` and ``[model]`` (the readings of
the paper, ``Model``; see ``scenarios/*.toml``).
Unknown sections or keys and wrong types are errors naming the key; command
line options override the file's values through ``Scenario.with_overrides``.
The bundled scenario files (``scenarios/``) are found by name: ``registry``,
``get``.
``GaitParams`` holds how a robot chooses its flips (``core.policy``) and
how they are predicted (``core.flips``). Lengths in sphere radii, angles in
radians.
"""
from __future__ import annotations

import dataclasses
import os
import re
import stat
import sys
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np

from . import robot
from .checks import brief, choice, cut, integer, number
from .crowd import ACTIVE_LOADS, check_active

# the [environment] and [spawn] sections (MAX_COORD also bounds the goal: beyond, its squares overflow)
from .envspec import ENVIRONMENTS, MAX_COORD, MAX_GAP, EnvSpec, ScenarioError, Spawn, resolve_path  # noqa: F401
from .registry import POLICIES, RECRUITMENT_RULES, SENSED_AT, STOP_RULES
from .registry import STRUCTURE_KINDS as STRUCTURES

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

#: Pivot joints: both, or the hinge alone (roll locked).
JOINTS = ("2dof", "hinge")
MEASURES = ("center", "sphere")
#: Where the paper is silent, the readings the model can take (``Model``; docs/fidelity.md):
#: each choice's name and its values, the record baseline (``RECORD_BASE``) first.
READINGS = {
    "force_unit": ("sphere", "robot"),
    "moment_unit": ("radius", "diameter", "none"),
    "moment_about": ("center", "sphere"),
    "axial": ("magnitude", "signed"),
    "sensed_at": SENSED_AT,
    "reversal": STOP_RULES,
    "recruit_contacts": ("nearest", "all"),
    "bond_contacts": ("all", "nearest"),
    "policy": POLICIES,
    "measure": ("sphere", "center"),
    "gap_measure": ("faces", "axes"),
    "recruit_rule": RECRUITMENT_RULES,
}
#: What every stored record's ``model`` is relative to: a record (and its run id) names the readings off
#: these (the model's readings when records began), so a record keeps its meaning when a default changes.
RECORD_BASE = {k: v[0] for k, v in READINGS.items()}
#: The adopted readings (``Model``'s defaults; evidence in "How the model maps to the paper"): the bridge's
#: gap between the edge cylinders' axes (the paper measures "to sphere centers"), moments in weight x sphere
#: diameter and the literal reversal (a return to a visited pose): at 10 seeds a cell, 10 of the 25 claims
#: and 9 of Table 1's 21 cells reproduce, against 7 and 3 before (docs/fidelity.md).
DEFAULTS = {**RECORD_BASE, "gap_measure": "axes", "moment_unit": "diameter", "reversal": "undo"}
#: Readings only a bridge uses (left out of the records of other structures).
BRIDGE_ONLY = ("gap_measure",)
#: Sphere weights in one unit of ``force_unit``, and sphere radii in one unit of ``moment_unit`` (none: no bending).
WEIGHT_UNITS = {"sphere": 1.0, "robot": float(robot.N_SPHERES)}
LENGTH_UNITS = {"radius": 1.0, "diameter": 2.0, "none": float("inf")}
MAX_ROBOTS = 5000
#: Largest J accepted: recruit values are int64 and J must be exact in float64.
MAX_J = 2**53
#: Seeds are numpy SeedSequence entropy, kept within int64.
MAX_SEED = 2**63 - 1
#: A scenario's F range: below MIN_F the forces' ratios to F overflow (a subnormal F), above MAX_F nothing is
#: recruited.
MIN_F, MAX_F = 1e-6, 1e6
#: A scenario's largest B: B**(force/F - 1) must stay a float for forces just above F.
MAX_B = 1e6
#: A scenario file is a small TOML text: at most this many bytes are read.
MAX_FILE_BYTES = 1 << 20
_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}")


@dataclass(frozen=True)
class Params:
    """ReactiveBuild's parameters: F, B, J (paper defaults); the bond strength (None: unbreakable; ``core.bonds``)."""

    F: float = 10.0
    B: float = 3.0
    J: int = 5
    bond_strength: float | None = None

    def __post_init__(self):
        object.__setattr__(self, "F", number(self.F, "F", lo=0.0, lo_open=True, error=ScenarioError))
        object.__setattr__(self, "B", number(self.B, "B", lo=1.0, lo_open=True, error=ScenarioError,
                                             why="with B <= 1 the recruit value never grows past 1"))
        object.__setattr__(self, "J", integer(self.J, "J", lo=1, hi=MAX_J, error=ScenarioError))
        if self.bond_strength is not None:  # None: unbreakable bonds, the paper
            object.__setattr__(self, "bond_strength", number(self.bond_strength, "bond_strength", lo=0.0,
                                                             lo_open=True, error=ScenarioError,
                                                             why="a stress, in weight per sphere radius^2"))


@dataclass(frozen=True)
class Model:
    """The model's reading of the paper where the paper is silent; the defaults are today's adopted ones.

    Each field is one choice, its values listed in ``READINGS``; a scenario
    file sets them in ``[model]``, the scenario command with ``--model
    KEY=VALUE``. ``docs/fidelity.md`` scores each reading against the
    paper's section 4, and ``docs/model.md`` ("The readings") gives the
    evidence for the defaults.

    Attributes:
        force_unit: the weight in which ``sensed_force`` is compared with
            F: ``sphere`` (one sphere's weight, the paper's FEM unit) or
            ``robot`` (a robot's: 3 sphere weights). ``sensed_force`` in the
            outputs stays in sphere weights.
        moment_unit: the length by which bending moments enter ``sensed_force``: ``radius`` (weight x
            sphere radius) or ``diameter``; ``none`` leaves bending out (an ablation, not a reading).
        moment_about: where an arm's bending moment is taken: at the
            robot's ``center`` or at the ``sphere``'s center.
        axial: ``magnitude`` (|axial|) or ``signed`` (tension positive; the
            mean floored at 0) in ``sensed_force``.
        sensed_at: which connections ``sensed_force`` averages: the
            robot's ``arms`` or its spheres' ``bonds`` (``core.sensing``).
        reversal: Algorithm 1's "the next step would reverse the last":
            ``progress`` (no flip gets closer to the goal than the robot's
            best by the margin, or the best returns to a pose it has been
            in) or ``undo`` (only the latter: the best next flip, closer or
            not, returns it to a pose it has been in). It applies to
            ``lookahead``, ``greedy`` and ``search`` (which also stops when
            its search reaches nothing closer), not ``naive``.
        recruit_contacts: which structure zones a climber asks for
            recruitment: the one each sphere touches most closely
            (``nearest``) or ``all`` it touches.
        bond_contacts: what a joining robot bonds to: ``all`` a sphere
            touches, or only the ``nearest``; a sphere's other contacts
            then rest unbonded and carry no load (the FEM has no contact).
        policy: the flip choice (``core.policy``).
        measure: the robot's distance to the goal: its ``sphere`` nearest
            the goal, or its ``center``.
        gap_measure: what a bridge's gap spans: the edge cylinders'
            ``axes`` (the default: the faces are then ``gap - 2 r`` apart;
            the paper measures "to sphere centers", and a sphere resting on
            an edge's top sits over its axis) or their facing ``faces``
            (the gap a robot must span; the default before 0.2).
        recruit_rule: the recruit value from the sensed force: ``paper`` (Algorithm 2) or a rule
            registered in ``core.registry.RECRUITMENT_RULES`` (the flip choice: ``POLICIES``).
    """

    force_unit: str = DEFAULTS["force_unit"]
    moment_unit: str = DEFAULTS["moment_unit"]
    moment_about: str = DEFAULTS["moment_about"]
    axial: str = DEFAULTS["axial"]
    sensed_at: str = DEFAULTS["sensed_at"]
    reversal: str = DEFAULTS["reversal"]
    recruit_contacts: str = DEFAULTS["recruit_contacts"]
    bond_contacts: str = DEFAULTS["bond_contacts"]
    policy: str = DEFAULTS["policy"]
    measure: str = DEFAULTS["measure"]
    gap_measure: str = DEFAULTS["gap_measure"]
    recruit_rule: str = DEFAULTS["recruit_rule"]

    def __post_init__(self):
        for name, allowed in READINGS.items():
            choice(getattr(self, name), allowed, f"model.{name}", error=ScenarioError)

    @property
    def weight_unit(self) -> float:
        """Sphere weights per unit of ``force_unit`` (what ``sensed_force`` is divided by before F)."""
        return WEIGHT_UNITS[self.force_unit]

    @property
    def length_unit(self) -> float:
        """Sphere radii per unit of ``moment_unit``."""
        return LENGTH_UNITS[self.moment_unit]

    def changed(self) -> dict[str, str]:
        """The readings that differ from the defaults, by name (empty for the defaults)."""
        return {k: getattr(self, k) for k in READINGS if getattr(self, k) != DEFAULTS[k]}

    def recorded(self, bridge: bool = True) -> dict[str, str]:
        """The readings a record names: those that differ from ``RECORD_BASE`` (a bridge's only if ``bridge``)."""
        return {k: getattr(self, k) for k in READINGS
                if getattr(self, k) != RECORD_BASE[k] and (bridge or k not in BRIDGE_ONLY)}

    def gait(self, **kw) -> "GaitParams":
        """``GaitParams`` with this model's policy, measure and reversal rule (``kw`` sets the rest)."""
        return GaitParams(**{"policy": self.policy, "measure": self.measure, "reversal": self.reversal, **kw})


def parse_readings(items) -> dict[str, str]:
    """``["KEY=VALUE", ...]`` (the command line's ``--model``) as a dict, checked against ``READINGS``."""
    out = {}
    for item in items or ():
        key, sep, value = str(item).partition("=")
        key, value = key.strip(), value.strip()
        if not sep or key not in READINGS:
            raise ScenarioError(f"--model takes KEY=VALUE with KEY one of {', '.join(READINGS)}, got {item!r}")
        if out.setdefault(key, choice(value, READINGS[key], f"model.{key}", error=ScenarioError)) != value:
            raise ScenarioError(f"--model {key} is given twice, as {out[key]} and {value}: give one")
    return out


@dataclass(frozen=True)
class Scenario:
    """One scenario, validated on construction."""

    name: str
    structure: str
    robots: int = 100
    seed: int = 0
    params: Params = field(default_factory=Params)
    environment: EnvSpec = field(default_factory=EnvSpec)
    goal: tuple = (0.0, 0.0, 65.0)
    spawn: Spawn = field(default_factory=Spawn)
    model: Model = field(default_factory=Model)
    active: int | None = None  # robots climbing at once (core.crowd); None: the paper's loop
    active_load: str = ACTIVE_LOADS[0]

    def __post_init__(self):
        object.__setattr__(self, "active", check_active(self.active, ScenarioError))
        choice(self.active_load, ACTIVE_LOADS, "scenario.active_load", error=ScenarioError)
        # the name becomes part of the default output folder: no paths, no odd characters
        if not isinstance(self.name, str) or not _NAME.fullmatch(self.name):
            raise ScenarioError(f"scenario.name must be letters, digits, '_', '-' or '.' (starting with a letter "
                                f"or digit, at most 64), got {brief(self.name)}")
        choice(self.structure, STRUCTURES, "scenario.structure", error=ScenarioError)
        object.__setattr__(self, "robots", integer(self.robots, "robots", lo=1, hi=MAX_ROBOTS, error=ScenarioError))
        object.__setattr__(self, "seed", integer(self.seed, "seed", lo=0, hi=MAX_SEED, error=ScenarioError))
        # a scenario's F and B in a sane range (the recruitment math itself takes any F > 0, B > 1)
        number(self.params.F, "F", lo=MIN_F, hi=MAX_F, error=ScenarioError, why="a threshold force, in sphere weights")
        number(self.params.B, "B", hi=MAX_B, error=ScenarioError)
        g = self.goal
        if not isinstance(g, (list, tuple)) or len(g) != 3:
            raise ScenarioError(f"goal.point must be three numbers, got {brief(g)}")
        object.__setattr__(self, "goal", tuple(number(x, "goal.point", lo=-MAX_COORD, hi=MAX_COORD,
                                                      error=ScenarioError) for x in g))
        kind = STRUCTURES.get(self.structure)
        if self.environment.kind == "mesh":  # any structure may stand on a mesh; its robots start in an area
            if self.spawn.area is None:
                raise ScenarioError("environment.kind = 'mesh' needs spawn.area = [[xmin, ymin], [xmax, ymax]]")
            return
        if self.environment.kind != kind.environment:
            raise ScenarioError(f"a {self.structure} needs environment.kind = {kind.environment!r}, "
                                f"got {brief(self.environment.kind)}")
        wrong = kind.check(self) if kind.check is not None else None
        if wrong:
            raise ScenarioError(wrong)

    @property
    def metric(self) -> str:
        """The scenario's metric: ``height``, ``depth`` or ``reach``."""
        return STRUCTURES.get(self.structure).metric

    def with_overrides(self, **kw) -> "Scenario":
        """A copy with command-line values applied (None means keep the file's value).

        ``model`` is a dict of readings (``Model`` fields) that replace the file's.
        """
        kw = {k: v for k, v in kw.items() if v is not None}
        if "model" in kw:
            unknown = sorted(set(kw["model"]) - set(READINGS))
            if unknown:
                raise ScenarioError(f"unknown model reading {unknown[0]!r}; choose from {', '.join(READINGS)}")
            kw["model"] = dataclasses.replace(self.model, **kw["model"])
        params = dataclasses.replace(self.params, **{k: kw.pop(k) for k in ("F", "B", "J", "bond_strength")
                                                    if k in kw})
        env = self.environment
        if "gap" in kw:
            if self.structure != "bridge":
                raise ScenarioError(f"--gap applies to a bridge only, not a {self.structure}")
            env = dataclasses.replace(env, gap=kw.pop("gap"))
        return dataclasses.replace(self, params=params, environment=env, **kw)


@dataclass(frozen=True)
class GaitParams:
    """How a robot chooses its flips, and how they are predicted. Defaults are the adopted policy.

    Attributes:
        policy: ``lookahead``, ``greedy``, ``naive`` or ``search`` (``core.policy``).
        joints: ``2dof`` (roll and hinge) or ``hinge`` (roll locked: the 1-DOF baseline).
        directions: joint-space directions tried per pivot (2dof), integer >= 2.
        max_angle: longest flip, radians of joint-space travel.
        sample_angle: path sampling step, radians (the contact is bisected below it).
        margin: the progress rule's margin, in sphere radii (``policy.progresses``).
        contact_tol: gap that counts as touching, in sphere radii.
        beam: candidates given a second flip by the look-ahead.
        search_nodes: poses the ``search`` policy expands.
        hang: whether a path that touches nothing may end where the robot hangs.
        lazy: look a second flip ahead only when no single flip makes progress.
        measure: ``sphere`` (the sphere nearest the goal) or ``center``: the robot's distance.
        max_flips: the flip budget of one robot.
        reversal: when a robot stops by reversal (``Model.reversal``, ``policy.choose``); the
            default is the model's, read once from ``DEFAULTS``.
    """

    policy: str = DEFAULTS["policy"]
    joints: str = "2dof"
    directions: int = 16
    max_angle: float = 1.2 * np.pi
    sample_angle: float = np.radians(6.0)
    margin: float = 0.05
    contact_tol: float = 1e-3
    beam: int = 4
    search_nodes: int = 40
    hang: bool = True
    lazy: bool = True
    measure: str = DEFAULTS["measure"]
    max_flips: int = 200
    reversal: str = DEFAULTS["reversal"]

    def __post_init__(self):
        choice(self.policy, POLICIES, "policy")
        choice(self.reversal, READINGS["reversal"], "reversal")
        choice(self.joints, JOINTS, "joints")
        choice(self.measure, MEASURES, "measure")
        integer(self.directions, "directions", lo=2)
        for name in ("max_angle", "sample_angle", "margin", "contact_tol"):
            number(getattr(self, name), name, lo=0.0, lo_open=True)
        for name in ("beam", "search_nodes", "max_flips"):
            integer(getattr(self, name), name, lo=1)

    def joint_dirs(self) -> np.ndarray:
        """Candidate directions (m, 2) in (d roll, d hinge) (a read-only array, shared)."""
        return _joint_dirs(self.joints, int(self.directions))


@lru_cache(maxsize=None)
def _joint_dirs(joints: str, directions: int) -> np.ndarray:
    if joints == "hinge":
        out = np.array([[0.0, 1.0], [0.0, -1.0]])
    else:
        phi = 2 * np.pi * np.arange(directions) / directions
        out = np.stack([np.sin(phi), np.cos(phi)], axis=1)
    out.flags.writeable = False
    return out


_SECTIONS = {
    "scenario": {"name", "structure", "robots", "seed", "description", "active", "active_load"},
    "params": {"F", "B", "J", "bond_strength"},
    "environment": {"kind", "cylinder_radius", "gap", "path", "scale", "offset"},
    "goal": {"point"},
    "spawn": {"min_distance", "spread", "area"},
    "model": set(READINGS),
}


def parse(data: dict, source: str = "<scenario>") -> Scenario:
    """A Scenario from parsed TOML ``data``; unknown sections and keys are errors naming them."""
    for sec, body in data.items():
        if sec not in _SECTIONS:
            raise ScenarioError(f"{source}: unknown section [{cut(sec)}] (allowed: {', '.join(_SECTIONS)})")
        if not isinstance(body, dict):
            raise ScenarioError(f"{source}: [{sec}] must be a table")
        for key in body:
            if key not in _SECTIONS[sec]:
                raise ScenarioError(f"{source}: unknown key {sec}.{cut(key)} "
                                    f"(allowed: {', '.join(sorted(_SECTIONS[sec]))})")
    sc = dict(data.get("scenario", {}))
    sc.pop("description", None)
    if "structure" not in sc:
        raise ScenarioError(f"{source}: missing key scenario.structure")
    sc.setdefault("name", sc["structure"])
    point = data.get("goal", {}).get("point", (0.0, 0.0, 65.0))
    if not isinstance(point, (list, tuple)):
        raise ScenarioError(f"{source}: goal.point must be three numbers, got {brief(point)}")
    try:
        env = EnvSpec(**resolve_path(data.get("environment", {}), source))
        return Scenario(params=Params(**data.get("params", {})), environment=env,
                        goal=tuple(point),
                        spawn=Spawn(**data.get("spawn", {})), model=Model(**data.get("model", {})), **sc)
    except ScenarioError as e:
        raise ScenarioError(f"{source}: {e}") from None


def read_text(path: str | Path, what: str = "scenario file", limit: int = MAX_FILE_BYTES) -> str:
    """The text of a small regular file (at most ``limit`` bytes, UTF-8).

    Raises:
        ScenarioError: not a regular file (a folder, a device, a pipe), larger
            than ``limit`` bytes, unreadable, or not UTF-8.
    """
    p = Path(path)
    try:
        # stat first: opening a FIFO would block, reading /dev/zero would never end
        st = os.stat(p)
        if not stat.S_ISREG(st.st_mode):
            raise ScenarioError(f"{what} {p} is not a regular file")
        if st.st_size > limit:
            raise ScenarioError(f"{what} {p} is {st.st_size} bytes; at most {limit} are read")
        fd = os.open(p, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
        with os.fdopen(fd, "rb") as f:
            if not stat.S_ISREG(os.fstat(f.fileno()).st_mode):  # replaced since the stat
                raise ScenarioError(f"{what} {p} is not a regular file")
            data = f.read(limit + 1)
    except OSError as e:
        raise ScenarioError(f"cannot read {what} {p}: {e.strerror}") from None
    if len(data) > limit:
        raise ScenarioError(f"{what} {p} is over {limit} bytes")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        raise ScenarioError(f"{p}: not a text (UTF-8) file") from None


def load(path: str | Path) -> Scenario:
    """Load and validate a scenario file (a regular UTF-8 file of at most ``MAX_FILE_BYTES``)."""
    p = Path(path)
    text = read_text(p)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(f"{p}: not valid TOML: {cut(str(e), 200)}") from None
    except RecursionError:
        raise ScenarioError(f"{p}: cannot be read: arrays or tables nested too deeply") from None
    try:
        return parse(data, str(p))
    except RecursionError:  # a deep structure reached the checks (they never recurse far, but be sure)
        raise ScenarioError(f"{p}: values nested too deeply") from None


# -- the bundled scenarios ----------------------------------------------------

def registry() -> dict[str, Path]:
    """Bundled scenario files by name."""
    return {p.stem: p for p in sorted(robot.scenarios_dir().glob("*.toml"))}


def get(name: str) -> Scenario:
    """A bundled scenario by name."""
    reg = registry()
    if name not in reg:
        raise ScenarioError(f"unknown scenario {brief(name)}; choose one of {', '.join(reg)} (or --scenario-file)")
    return load(reg[name])


def describe(path: Path) -> str:
    """The ``description`` of a scenario file (empty if it has none)."""
    d = tomllib.loads(path.read_text()).get("scenario", {})
    return d.get("description", "")
