"""Configuration: the scenario schema, frozen, validated dataclasses loaded from TOML.

A scenario file has the sections ``[scenario]``, ``[params]``,
``[environment]``, ``[goal]``, ``[spawn]``, ``[model]`` (the readings of
the paper, ``Model``; see ``scenarios/*.toml``) and ``[robot]`` (its
``kind``, a ``core.robots`` name; FireAnt3D when absent).
Unknown sections or keys and wrong types are errors naming the key; command
line options override the file's values through ``Scenario.with_overrides``.
The bundled scenario files (``scenarios/``) are found by name: ``registry``,
``get``.
The readings of the paper (``Model``) and the gait's parameters
(``GaitParams``) are ``core.readings``'s, named here too. Lengths in sphere
radii.
"""
from __future__ import annotations

import dataclasses
import os
import re
import stat
import sys
from dataclasses import dataclass, field
from pathlib import Path

from . import robot
from .checks import brief, choice, cut, integer, number
from .crowd import ACTIVE_LOADS, check_active

# the [environment] and [spawn] sections (MAX_COORD also bounds the goal: beyond, its squares overflow)
from .envspec import ENVIRONMENTS, MAX_COORD, MAX_GAP, EnvSpec, ScenarioError, Spawn, resolve_path  # noqa: F401

# the model's readings and the gait's parameters (their own module; named here too, where they always were)
from .readings import (  # noqa: F401
    BRIDGE_ONLY,
    DEFAULTS,
    JOINTS,
    KEYS,
    LENGTH_UNITS,
    MEASURES,
    PARAMETERS,
    READINGS,
    RECORD_BASE,
    WEIGHT_UNITS,
    GaitParams,
    Model,
    parse_readings,
)
from .registry import POLICIES, ROBOTS  # noqa: F401
from .registry import STRUCTURE_KINDS as STRUCTURES

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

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
    robot: str = ROBOTS.bundled[0]  # the robot kind (core.robots; [robot] kind, --robot): fireant3d, the paper's

    def __post_init__(self):
        object.__setattr__(self, "active", check_active(self.active, ScenarioError))
        choice(self.active_load, ACTIVE_LOADS, "scenario.active_load", error=ScenarioError)
        # the name becomes part of the default output folder: no paths, no odd characters
        if not isinstance(self.name, str) or not _NAME.fullmatch(self.name):
            raise ScenarioError(f"scenario.name must be letters, digits, '_', '-' or '.' (starting with a letter "
                                f"or digit, at most 64), got {brief(self.name)}")
        choice(self.structure, STRUCTURES, "scenario.structure", error=ScenarioError)
        choice(self.robot, ROBOTS, "robot.kind", error=ScenarioError)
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
            unknown = sorted(set(kw["model"]) - set(KEYS))
            if unknown:
                raise ScenarioError(f"unknown model reading {unknown[0]!r}; choose from {', '.join(KEYS)}")
            kw["model"] = dataclasses.replace(self.model, **kw["model"])
        params = dataclasses.replace(self.params, **{k: kw.pop(k) for k in ("F", "B", "J", "bond_strength")
                                                    if k in kw})
        env = self.environment
        if "environment" in kw:  # [environment] keys, as a scenario file's
            keys = dict(kw.pop("environment"))
            unknown = sorted(set(keys) - _SECTIONS["environment"])
            if unknown:
                raise ScenarioError(f"unknown environment key {cut(unknown[0])!r} "
                                    f"(allowed: {', '.join(sorted(_SECTIONS['environment']))})")
            env = dataclasses.replace(env, **keys)
        if "gap" in kw:
            if self.structure != "bridge":
                raise ScenarioError(f"--gap applies to a bridge only, not a {self.structure}")
            env = dataclasses.replace(env, gap=kw.pop("gap"))
        return dataclasses.replace(self, params=params, environment=env, **kw)




_SECTIONS = {
    "scenario": {"name", "structure", "robots", "seed", "description", "active", "active_load"},
    "robot": {"kind"},
    "params": {"F", "B", "J", "bond_strength"},
    "environment": {"kind", "cylinder_radius", "gap", "path", "scale", "offset", "far_yaw", "far_offset"},
    "goal": {"point"},
    "spawn": {"min_distance", "spread", "area"},
    "model": set(KEYS),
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
                        goal=tuple(point), robot=data.get("robot", {}).get("kind", ROBOTS.bundled[0]),
                        spawn=Spawn(**data.get("spawn", {})), model=Model(**data.get("model", {})), **sc)
    except ScenarioError as e:
        raise ScenarioError(f"{source}: {e}") from None


def read_text(path: str | Path, what: str = "scenario file", limit: int = MAX_FILE_BYTES) -> str:
    """The text of a small regular file (at most ``limit`` bytes, UTF-8).

    Raises:
        ScenarioError: not a regular file (a folder, a device, a pipe), larger
            than ``limit`` bytes, unreadable, or not UTF-8.
    """
    if str(path) == "":
        raise ScenarioError(f"{what}: give a file name, got an empty one")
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
    text = read_text(path)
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
