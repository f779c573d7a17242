"""The robot interface: what ReactiveBuild needs of a robot, and the two bundled robots.

ReactiveBuild (Algorithms 1 and 2) asks a robot for little: bodies with
contact zones (where it senses, bonds and is recruited), a rule for where
it may bond, steps toward a goal that can be reversed, a truss model of
its body and bonds for the section 3 FEM, a URDF, and a way for an engine
to carry out a step. A ``RobotKind`` names each, and the build loop and
the command reach a robot only through its kind, registered by name in
``core.registry.ROBOTS``; ``[robot] kind`` in a scenario file and
``--robot`` on the command line choose one.

Bundled:

* ``fireant3d`` (the default, the paper's robot): three spheres around a
  center body, contact zones its spheres; it bonds anywhere on a sphere's
  surface; it steps by flipping about a bonded sphere (``core.flips``,
  ``core.policy``) under joint control in Bullet (``sim.climber``); its
  truss puts a tetrahedron of nodes in each sphere and the center
  (``core.truss``); built by ``sim.loop``.
* ``cube``: a lattice module (``core.cube``), contact zones its six faces;
  it bonds only face to face, aligned on its lattice; it steps by pivoting
  about an edge (``core.lattice``, ``core.lattice_climb``), planned
  engine-free and carried out in Bullet by a driven hinge at the edge
  (``sim.cube``); its truss has its eight corners as nodes, fully connected
  (``core.lattice_truss``); built by ``core.lattice_build``.

A kind refers to its build and command functions by ``"module:function"``
names, imported when first used, so that this engine-free module names the
Bullet side without importing it. This module imports no physics engine.
"""
from __future__ import annotations

import importlib
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from . import cube, robot
from .registry import ROBOTS


def _resolve(ref: str | Callable) -> Callable:
    """A callable, or the function a ``"module:function"`` name refers to."""
    if callable(ref):
        return ref
    module, _, name = ref.partition(":")
    return getattr(importlib.import_module(module), name)


@dataclass(frozen=True)
class RobotKind:
    """One robot, as ReactiveBuild sees it.

    Attributes:
        name: its registered name (``[robot] kind``, ``--robot``).
        description: one line, for listings.
        zones: its contact zones (``"3 spheres"``): where it senses, bonds and is recruited.
        n_zones: how many zones one robot has.
        bonding: where it may bond.
        steps: how it steps toward a goal.
        truss: its truss model (section 3's FEM).
        mass: one robot's mass, in sphere masses.
        urdf: its URDF file (a path, or a callable returning one).
        build: ``build(scenario, **hooks) -> result``, a callable or a ``"module:function"``
            name: the run, with ``summary()`` and ``rows`` (and ``files()`` when its files are
            not FireAnt3D's). ``sim.build.run`` calls it.
        command: ``command(scenario, gait, out, args, exiting) -> exit status``, a callable or a
            ``"module:function"`` name: the scenario command's run (data, then media).
        media: the scenario command's media it makes (of ``video``, ``snapshot``, ``view``).
        check: ``check(scenario)`` raising ``ScenarioError`` for what the robot does not take,
            a callable or a ``"module:function"`` name, or None; run before anything is written.
        media_check: ``media_check(scenario, media)`` raising ``ScenarioError`` for media (of
            ``media``) the robot cannot make of this scenario, a callable or a ``"module:function"``
            name, or None; run before anything is written.
    """

    name: str
    description: str
    zones: str
    n_zones: int
    bonding: str
    steps: str
    truss: str
    mass: float
    urdf: Path | Callable[[], Path]
    build: str | Callable
    command: str | Callable
    media: tuple[str, ...] = ("video", "snapshot", "view")
    check: str | Callable | None = None
    media_check: str | Callable | None = None

    def urdf_path(self) -> Path:
        """The robot's URDF file."""
        return Path(self.urdf() if callable(self.urdf) else self.urdf)

    def builder(self) -> Callable:
        """The build function (imported on first use)."""
        return _resolve(self.build)

    def commander(self) -> Callable:
        """The scenario command's run function (imported on first use)."""
        return _resolve(self.command)

    def validate(self, scenario) -> None:
        """Raise ``ScenarioError`` for what this robot does not take in ``scenario`` (its ``check``)."""
        if self.check is not None:
            _resolve(self.check)(scenario)

    def validate_media(self, scenario, media: tuple[str, ...]) -> None:
        """Raise ``ScenarioError`` if this robot cannot make ``media`` (``"video"``, ...) of ``scenario``."""
        if self.media_check is not None and media:
            _resolve(self.media_check)(scenario, media)


ROBOTS.register("fireant3d", RobotKind(
    name="fireant3d", description="FireAnt3D: three spheres around a center body (the paper's robot)",
    zones=f"{robot.N_SPHERES} spheres", n_zones=robot.N_SPHERES,
    bonding="anywhere on a sphere's surface (amorphous)",
    steps="flips its body about a bonded sphere until another sphere touches something",
    truss="a node tetrahedron in each sphere and the center, fully connected; bonds join tetrahedra",
    mass=robot.N_SPHERES * robot.SPHERE_MASS + robot.CENTER_MASS, urdf=robot.urdf_path,
    build="rb_bullet.sim.loop:run", command="rb_bullet.scenario:run_fireant3d"))

ROBOTS.register("cube", RobotKind(
    name="cube", description="a lattice module: a cube that pivots about its edges (as 3D M-Blocks move)",
    zones=f"{cube.N_FACES} faces", n_zones=cube.N_FACES,
    bonding="face to face only, aligned on its lattice",
    steps="pivots 90 degrees about an edge onto a neighbouring face, or 180 over a convex edge",
    truss="its 8 corners as nodes, fully connected (28 bars); a face bond links the 4 corner pairs",
    mass=cube.MASS, urdf=cube.urdf_path,
    build="rb_bullet.sim.cube_build:build", command="rb_bullet.lattice_run:run",
    media=("video", "snapshot"), check="rb_bullet.core.lattice_build:check",
    media_check="rb_bullet.lattice_run:check_media"))
