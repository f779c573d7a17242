"""Bond strength, engine-free: which bonds break, what is left without a load path, and rebonding.

The paper's bonds never break. With a bond strength S (``Params.bond_strength``,
in the stress unit of ``structure.json``: weight per sphere radius squared,
``truss.contact_stress``), a bond whose stress exceeds S fails. The rule,
``BREAK_RULE = "weakest-first"``: after each truss solve, the single most
stressed bond above S breaks (ties: the earliest bond), the truss is solved
again without it, and so on until every remaining bond holds. Breaking one
bond at a time lets the load that bond carried move to its neighbours before
they are judged, so a cascade happens only where the redistributed load
really exceeds S; breaking every bond above S at once would also break bonds
that only looked overloaded while the weakest one still stood. The part that
loses its load path is left out of each later solve (its weight no longer
loads the rest, as when it falls away).

This module changes ``Structure`` objects only (it imports no physics
engine): ``without_bonds`` and ``rebuilt`` make new structures, ``settle``
runs the rule, ``loose_parts`` lists the robots that must fall, grouped by
the bonds that still hold them together.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from . import truss
from .robot import N_SPHERES, SPHERE_RADIUS
from .structure import Structure

#: The break rule (the only one): the most stressed bond first, a re-solve after each break.
BREAK_RULE = "weakest-first"
#: Most bonds broken in one ``settle`` (a guard; a 1000-robot structure has about 4000 bonds).
MAX_BREAKS = 100_000
#: A gap up to this (sphere radii) between a fallen sphere and what it rests on counts as touching.
REBOND_TOL = 0.05


@dataclass
class Settled:
    """What ``settle`` returns.

    Attributes:
        structure: the structure without the broken bonds.
        fem: its last truss solve (every bond at most S).
        broken: the bonds broken, in order, as ``structure.Bond`` values of the structure given.
        stresses: the stress of each broken bond when it broke (weight / radius^2).
    """

    structure: Structure
    fem: truss.TrussResult
    broken: list = field(default_factory=list)
    stresses: list = field(default_factory=list)


def without_bonds(st: Structure, drop) -> Structure:
    """A copy of ``st`` without the bonds whose indices are in ``drop`` (robots unchanged, ids kept)."""
    drop = set(int(i) for i in drop)
    new = Structure()
    for c, s in zip(st.centers, st.spheres):
        new.add_robot(c, s)
    for i, b in enumerate(st.bonds):
        if i not in drop:
            new.add_bond(b.a, b.b, b.point)
    return new


def settle(st: Structure, strength: float, fem: truss.TrussParams, guess=None) -> Settled:
    """Solve the truss and break bonds by ``BREAK_RULE`` until every bond holds at most ``strength``.

    Args:
        st: the structure (not changed).
        strength: S, in weight / sphere radius^2.
        fem: truss parameters.
        guess: a previous solve to start from (``truss.solve``).

    Returns:
        A ``Settled``: the structure left, its solve, the broken bonds and their stresses.
    """
    res = truss.solve(st, fem, guess=guess)
    out = Settled(st, res)
    while len(res.bond_stress) and res.peak_stress > strength:
        if len(out.broken) >= MAX_BREAKS:  # pragma: no cover - a guard, never reached by a real structure
            raise RuntimeError(f"more than {MAX_BREAKS} bonds broke in one settle")
        i = int(np.argmax(res.bond_stress))  # the first of equal maxima
        out.broken.append(out.structure.bonds[i])
        out.stresses.append(float(res.bond_stress[i]))
        out.structure = without_bonds(out.structure, [i])
        res = truss.solve(out.structure, fem, guess=res)
    out.fem = res
    return out


def components(st: Structure) -> np.ndarray:
    """(n,) a label per robot: robots joined by robot-robot bonds share it (labels 0.., in robot order)."""
    n = st.n_robots
    a, b, _ = st.bond_table()
    robot = b[:, 0] >= 0
    g = coo_matrix((np.ones(int(robot.sum())), (a[robot, 0], b[robot, 0])), shape=(n, n))
    _, label = connected_components(g, directed=False)
    # relabel in order of each component's first robot, so labels do not depend on scipy's numbering
    first = {}
    return np.array([first.setdefault(int(x), len(first)) for x in label], dtype=int)


def loose_parts(st: Structure) -> list[list[int]]:
    """The robots without a load path to the environment, one list per rigid part (by their bonds).

    Returns:
        Lists of robot ids (ascending), ordered by their first robot; empty when all is grounded.
    """
    grounded = st.connected_to_env()
    label = components(st)
    parts: dict[int, list[int]] = {}
    for i in np.flatnonzero(~grounded):
        parts.setdefault(int(label[i]), []).append(int(i))
    return [parts[k] for k in sorted(parts, key=lambda k: parts[k][0])]


def rebuilt(st: Structure, moved: dict, lost, new_bonds=()) -> tuple[Structure, list[int]]:
    """The structure after a fall: robots moved, lost robots removed (ids renumbered), new bonds added.

    Args:
        st: the structure before the fall.
        moved: robot id -> ``(R, t)``, the rigid motion of its fall (R (3, 3), t (3,)):
            its center c becomes ``R c + t``, and so do its spheres and its bonds' points.
        lost: robot ids removed (with every bond they had).
        new_bonds: ``(a, b, point)`` in the old ids (``b`` None for the environment): where the
            fallen robots touch, bonded.

    Returns:
        ``(structure, keep)``: the new structure and, per new robot id, its old id.
    """
    lost = set(int(i) for i in lost)
    keep = [i for i in range(st.n_robots) if i not in lost]
    new_id = {old: k for k, old in enumerate(keep)}

    def move(i, x):
        if i not in moved:
            return np.asarray(x, dtype=float)
        R, t = moved[i]
        return np.asarray(R) @ np.asarray(x, dtype=float) + np.asarray(t)

    new = Structure()
    for i in keep:
        new.add_robot(move(i, st.centers[i]), np.array([move(i, s) for s in st.spheres[i]]))
    old = [(b.a, b.b, b.point, True) for b in st.bonds]
    for a, b, p, was in old + [(a, b, p, False) for a, b, p in new_bonds]:
        if a[0] in lost or (b is not None and b[0] in lost):
            continue
        if was and a[0] in moved:  # an old bond of a part that fell moves with it (both ends did)
            p = move(a[0], p)
        new.add_bond((new_id[a[0]], a[1]), None if b is None else (new_id[b[0]], b[1]), p)
    return new, keep


def rebond(st: Structure, fallen, env, tol: float = REBOND_TOL, nearest: bool = False) -> Structure:
    """Bond each sphere of the robots ``fallen`` to everything it touches where they came to rest.

    With ``nearest`` (``Model.bond_contacts``) a sphere bonds only the one thing it touches most closely.

    Args:
        st: the structure, the fallen robots already where they rest (changed in place).
        fallen: ids of the robots that fell.
        env: the environment (``core.env.Environment``).
        tol: a gap up to this (sphere radii) counts as touching (Bullet rests bodies within its
            contact margin of each other, not exactly at contact).

    Returns:
        ``st``.
    """
    from .flips import Obstacles  # flips imports the policy's world model; only a fall needs it

    sp = st.spheres.reshape(-1, 3)
    owners = np.array([(i, k) for i in range(st.n_robots) for k in range(N_SPHERES)]).reshape(-1, 2)
    obs = Obstacles(env, sp, owners)
    for i in fallen:
        for k in range(N_SPHERES):
            c = st.spheres[i, k]
            found = [(p, q) for p, q in obs.partners(c, tol) if p == "env" or p[0] != i]
            if nearest and found:   # the one with the smallest gap
                found = [min(found, key=lambda f, c=c: _gap(c, f))]
            for partner, point in found:
                st.add_bond((i, k), None if partner == "env" else partner, point)
    return st


def _gap(center, found) -> float:
    """The gap between a sphere at ``center`` and what it touches, ``found`` = (partner, contact point)."""
    d = float(np.linalg.norm(center - found[1])) - SPHERE_RADIUS
    return d if found[0] == "env" else 2.0 * d


def unbonded(st: Structure) -> list[int]:
    """Ids of the robots with no bond at all."""
    a, b, _ = st.bond_table()
    has = np.zeros(st.n_robots, dtype=bool)
    has[a[:, 0]] = True
    has[b[b[:, 0] >= 0, 0]] = True
    return [int(i) for i in np.flatnonzero(~has)]


def displacement(st: Structure, moved: dict) -> float:
    """The largest distance a sphere of the robots in ``moved`` (id -> (R, t)) moves, in sphere radii (0: none)."""
    d = 0.0
    for i, (R, t) in moved.items():
        s = st.spheres[i]
        d = max(d, float(np.max(np.linalg.norm(s @ np.asarray(R).T + t - s, axis=1))))
    return d
