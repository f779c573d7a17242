"""The lattice module ("cube"): geometry constants, their one home.

A second robot beside FireAnt3D: a rigid cubic module that moves by
pivoting about one of its edges onto a neighbouring face (the pivoting-cube
model of modular robotics, as 3D M-Blocks move) and bonds only face to face,
aligned on its lattice. ReactiveBuild's two algorithms run on it unchanged;
its contact zones are its six faces.

This module imports no physics engine.

Units: as everywhere in the package, lengths in sphere radii and masses in
sphere masses, so that the two robots are measured on one scale.

Sizing (a named choice; the paper has no lattice robot): one pivot moves a
module by one edge, and a FireAnt3D flip on flat ground moves its center by
``robot.STEP`` = 2 ``ARM`` = 2.4. The module's edge is that step, so both
robots cover ground at the same rate a step, and the module weighs what a
FireAnt3D weighs (three spheres and the center body), so both load a
structure alike.
"""
from __future__ import annotations

from dataclasses import dataclass

from . import robot

#: Edge length of one module (the lattice pitch), in sphere radii.
EDGE = robot.STEP
#: Mass of one module, in sphere masses: a whole FireAnt3D's.
MASS = robot.N_SPHERES * robot.SPHERE_MASS + robot.CENTER_MASS
#: Number of faces (the module's contact zones, as FireAnt3D's spheres are its).
N_FACES = 6
#: Unit outward normals of the faces, in face-index order: +x, -x, +y, -y, +z, -z.
FACE_NORMALS = ((1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1))
#: Module color (RGB), distinct from FireAnt3D's spheres.
COLOR = (0.85, 0.70, 0.25)


@dataclass(frozen=True)
class Pivot:
    """One step of a module: a rigid turn about one of its edges, cell to cell.

    The lattice planner (engine-free) chooses it; the Bullet executor carries
    it out under joint control, a driven hinge on ``edge_point``/``edge_axis``.

    Attributes:
        start: the lattice cell the module leaves, integer (i, j, k); the cell's
            center is at ``EDGE * (i, j, k)`` plus the lattice origin.
        end: the lattice cell it lands in.
        edge_point: a point on the pivot edge (3,), in sphere radii, world frame.
        edge_axis: the pivot edge's unit direction (3,); the module turns by
            ``angle`` about it by the right-hand rule.
        angle: the turn, in radians: +-pi/2 onto a face of a neighbour
            (a flat step or a climb onto a wall), +-pi over a convex edge.
    """

    start: tuple[int, int, int]
    end: tuple[int, int, int]
    edge_point: tuple[float, float, float]
    edge_axis: tuple[float, float, float]
    angle: float
