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


# ---------------------------------------------------------------- the URDF

#: Mass of the ``pivot`` link (the hinge's housing on the pivot edge; tiny but positive), in sphere masses.
PIVOT_MASS = 0.01
#: Principal moment of the ``pivot`` link (it has no geometry), in sphere masses x sphere radii^2.
PIVOT_INERTIA = 1e-5
#: Gap each face of the collision box keeps inside the module's cell, in sphere radii: a module's collision
#: box has edge ``EDGE - 2 * CLEARANCE`` (its visual box is the full ``EDGE``). Modules of the model touch
#: face to face and turn on shared edges; a physics engine would find contacts exactly there, at every
#: step of every pivot, with normals it cannot resolve (coincident edges and faces). With the clearance a
#: pivot the lattice allows touches nothing, so any contact is something in the way. 0.01 is 0.4% of the edge.
CLEARANCE = 0.01
#: Link names, in Bullet's link-index order (the base ``pivot`` is link -1; joint 0 has child link 0).
LINK_NAMES = ("cube",)
#: Joint names, in Bullet's joint-index order.
JOINT_NAMES = ("hinge",)
#: Bullet index of the hinge joint and of the cube link (its child).
HINGE = 0


def cube_inertia(mass: float, edge: float) -> float:
    """Principal moment of a solid cube about its center, ``mass * edge^2 / 6`` (any axis through it)."""
    return mass * edge * edge / 6.0


def urdf_text() -> str:
    """The module's URDF, generated from the constants above.

    Two links: the base ``pivot`` (no geometry, ``PIVOT_MASS``) sits on the
    pivot edge, and ``cube`` (the module, a solid box of edge ``EDGE`` and
    mass ``MASS``) hangs on the continuous joint ``hinge`` about the base's
    +x axis. In the link frames the edge is the x axis; the cube spans
    ``|x| <= EDGE/2``, ``0 <= y, z <= EDGE`` (its center at
    ``(0, EDGE/2, EDGE/2)``), so the hinge lies along one of its edges and a
    positive angle tips it toward -y. Its collision box is ``CLEARANCE``
    smaller on every side than its visual box. See ``urdf/README.md``.

    Returns:
        The whole file as a string (standard URDF; no engine-specific tags).
    """
    f, v = robot._fmt, robot._vec
    h = 0.5 * EDGE
    i_c = cube_inertia(MASS, EDGE)
    at = f'      <origin xyz="0 {f(h)} {f(h)}" rpy="0 0 0"/>\n'
    box = f'{at}      <geometry><box size="{v((EDGE,) * 3)}"/></geometry>\n'
    inner = f'{at}      <geometry><box size="{v((EDGE - 2 * CLEARANCE,) * 3)}"/></geometry>\n'
    return "".join([
        '<?xml version="1.0"?>\n',
        "<!-- Generated by rb_bullet.core.cube.urdf_text(); do not edit by hand. -->\n",
        '<robot name="cube">\n',
        f'  <material name="cube_color"><color rgba="{v(COLOR)} 1"/></material>\n',
        '  <link name="pivot">\n',
        robot._inertial(PIVOT_MASS, PIVOT_INERTIA),
        "  </link>\n",
        '  <link name="cube">\n',
        "    <inertial>\n",
        f'      <origin xyz="0 {f(h)} {f(h)}" rpy="0 0 0"/>\n',
        f'      <mass value="{f(MASS)}"/>\n',
        f'      <inertia ixx="{f(i_c)}" ixy="0" ixz="0" iyy="{f(i_c)}" iyz="0" izz="{f(i_c)}"/>\n',
        "    </inertial>\n",
        f'    <visual>\n{box}      <material name="cube_color"/>\n    </visual>\n',
        f"    <collision>\n{inner}    </collision>\n",
        "  </link>\n",
        '  <joint name="hinge" type="continuous">\n',
        '    <parent link="pivot"/>\n    <child link="cube"/>\n',
        '    <origin xyz="0 0 0" rpy="0 0 0"/>\n',
        '    <axis xyz="1 0 0"/>\n',
        '    <dynamics damping="0" friction="0"/>\n',
        "  </joint>\n",
        "</robot>\n",
    ])


def urdf_path():
    """Path of the checked-in ``cube.urdf`` (a real file), from a checkout or an installed package."""
    p = robot._data_dir("urdf") / "cube.urdf"
    if not p.is_file():
        raise FileNotFoundError(f"{p} is missing")
    return p


def write_urdf(path=None):
    """Write the generated URDF (default: the checkout's ``urdf/cube.urdf``); returns its path."""
    from pathlib import Path

    p = Path(path) if path else robot._CHECKOUT / "urdf" / "cube.urdf"
    p.write_text(urdf_text())
    return p


if __name__ == "__main__":  # python -m rb_bullet.core.cube  regenerates the checked-in file
    print(write_urdf())
