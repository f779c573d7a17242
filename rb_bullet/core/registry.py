"""Registries: the named implementations of each choice the algorithm leaves open.

A registry maps a name (what a scenario file's ``[model]`` table and
``--model KEY=VALUE`` say) to an implementation. The bundled implementations
are registered exactly as a user's would be, by ``register`` in the module
that defines them; their names are declared up front, so that a scenario can
be validated without importing that module, and the module is imported the
first time an implementation is asked for.

    from rb_bullet.core.registry import RECRUITMENT_RULES

    @RECRUITMENT_RULES.register("linear")
    def linear(sensed_force, F, B, J):
        ...

A registry is also a sequence of its names (bundled first, in their declared
order, then the user's in the order registered), so that it stands wherever a
tuple of allowed values does (``config.READINGS``, ``checks.choice``).
"""
from __future__ import annotations

import importlib
import re
from collections.abc import Sequence
from typing import Any

from .envspec import ScenarioError

_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_.-]{0,63}")


class Registry(Sequence):
    """Named implementations of one open choice.

    Args:
        kind: what is registered, for messages (``"climbing policy"``).
        bundled: the names the package itself registers, in order (the first is the default).
        module: the module that registers the bundled names (imported on first lookup).
        interface: what an implementation is, for the docs and messages.
    """

    def __init__(self, kind: str, bundled: tuple[str, ...], module: str, interface: str = ""):
        self.kind, self.module, self.interface = kind, module, interface
        self._bundled = tuple(bundled)
        self._names: list[str] = list(bundled)
        self._items: dict[str, Any] = {}
        self._loaded = False

    # -- the names: a sequence, like a tuple of allowed values --------------
    def __getitem__(self, i):
        return self._names[i]

    def __len__(self) -> int:
        return len(self._names)

    def __contains__(self, name) -> bool:
        return name in self._names

    @property
    def bundled(self) -> tuple[str, ...]:
        """The names the package itself registers, in order."""
        return self._bundled

    def __repr__(self) -> str:
        return f"Registry({self.kind!r}: {', '.join(self._names)})"

    # -- registering and looking up -------------------------------------------
    def register(self, name: str, obj: Any = None, *, replace: bool = False):
        """Register ``obj`` under ``name``; without ``obj``, a decorator that registers what it decorates.

        Raises:
            ValueError: a name that is not letters, digits, ``_``, ``-`` or ``.`` (starting with a
                letter), or one already registered (unless ``replace``).
        """
        if obj is None:
            return lambda fn: self.register(name, fn, replace=replace)
        if not isinstance(name, str) or not _NAME.fullmatch(name):
            raise ValueError(f"a {self.kind} name must be letters, digits, '_', '-' or '.', starting with a "
                             f"letter (at most 64), got {name!r}")
        if name in self._items and not replace:
            raise ValueError(f"{self.kind} {name!r} is registered already (replace=True to replace it)")
        self._items[name] = obj
        if name not in self._names:
            self._names.append(name)
        return obj

    def get(self, name: str) -> Any:
        """The implementation registered as ``name``.

        Raises:
            ScenarioError: (a ValueError) an unknown name (the message lists the known ones).
        """
        self._load()
        if name not in self._items:
            raise ScenarioError(f"unknown {self.kind} {name!r}; choose one of {', '.join(self._names)}")
        return self._items[name]

    def _load(self) -> None:
        if not self._loaded:
            self._loaded = True
            importlib.import_module(self.module)
            missing = [n for n in self._bundled if n not in self._items]
            if missing:  # pragma: no cover - the package's own modules register what they declare
                raise RuntimeError(f"{self.module} did not register the {self.kind} {', '.join(missing)}")


#: Which flip a climbing robot takes next, or why it stops (Algorithm 1; ``core.policy``).
POLICIES: Registry = Registry(
    "climbing policy", ("lookahead", "greedy", "naive", "search"), "rb_bullet.core.policy",
    "choose(pose, bonded, obs, goal, params, best_so_far, last_pivot, visited) -> (Flip | None, reason | None)")

#: A robot's recruit value from the force it senses (Algorithm 2's first line; ``core.recruitment``).
RECRUITMENT_RULES: Registry = Registry(
    "recruitment rule", ("paper",), "rb_bullet.core.recruitment",
    "rule(sensed_force (n,) in F's unit, F, B, J) -> (n,) int64 recruit values in [0, J]")

#: Algorithm 1's stop by reversal: whether a robot's best next flip would take it back (``core.policy``).
STOP_RULES: Registry = Registry(
    "stop rule", ("progress", "undo", "nearest"), "rb_bullet.core.policy",
    "reverses(best: Flip, best_so_far, params, visited[, pose=None, goal=None]) -> bool: True stops the robot "
    "(reason 'reversal'); a rule that names pose and goal gets the robot's pose now and its goal")

#: Which connections a robot's sensed force averages (the paper's section 3; ``core.sensing``).
SENSED_AT: Registry = Registry(
    "sensed-force reading", ("arms", "bonds"), "rb_bullet.core.sensing",
    "sense(connections: core.sensing.Connections, per) -> (n,) sensed forces; per(axial, bending) gives each "
    "connection's value as the axial reading adds them")

#: What a structure is: its environment, goals, spawn rule and metric (``core.layout.StructureKind``).
STRUCTURE_KINDS: Registry = Registry(
    "structure kind", ("tower", "chain", "cantilever", "bridge"), "rb_bullet.core.layout",
    "a core.layout.StructureKind")

#: What a robot is to ReactiveBuild: its zones, bonding, steps, truss, URDF and build (``core.robots.RobotKind``).
ROBOTS: Registry = Registry(
    "robot", ("fireant3d", "cube"), "rb_bullet.core.robots", "a core.robots.RobotKind")
