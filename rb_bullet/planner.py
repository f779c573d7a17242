"""Choosing the next flip (Algorithm 1), engine-free.

A candidate flip is a pivot (a bonded sphere) and a direction in the pivot's
joint space, ``(d roll, d hinge) = (sin phi, cos phi)``. Along it the free
spheres sweep known paths (``kinematics.path_points``); the flip ends at the
first new contact of either free sphere with the environment or a joined
robot's sphere. That contact is found by sampling the path every
``GaitParams.sample_angle`` (a free sphere moves at most about 0.1 radius per
sample, far less than any obstacle's size, so nothing is tunnelled through)
and refining by bisection. The physics engine then executes only the chosen
flip (``gait.py``).

Policies:

* ``lookahead`` (default): every feasible candidate is scored by the
  robot's distance to the goal after it, and, looking one flip further
  (only when no single flip makes progress, with ``lazy``, the default), by
  the best distance reachable in two flips. The robot takes the
  candidate with the best two-flip score; it stops with ``reversal`` when no
  candidate brings it closer than its best distance so far (``progresses``),
  or its best next step would return it to a pose it has been in: its best
  next step would take it back.
* ``greedy``: the same with a one-flip horizon.
* ``naive``: the paper's literal reading: pivot on the bonded sphere closest
  to the goal; stop when the same sphere comes up as pivot twice in a row.

``joints="hinge"`` restricts directions to the pure hinge (roll locked): the
1-DOF baseline.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from . import robot
from .env import Environment
from .kinematics import OFFSETS, THETA, Pose, path_points, pose_after, rot_y, rot_z

POLICIES = ("search", "lookahead", "greedy", "naive")
JOINTS = ("2dof", "hinge")
MEASURES = ("center", "sphere")
DIAM = 2.0 * robot.SPHERE_RADIUS
#: How far a flat-ground flip moves the center.
STEP = 2.0 * robot.ARM
#: Free spheres stay within this distance of the pivot's center during a flip.
#: A free sphere within this gap of something at a flip's start counts as resting on it.
LIFT_TOL = 0.05
#: Least rate (radii per radian of travel) at which a resting sphere must lift off, and a
#: landing sphere come in; slower is sliding or grazing, which the gait does not do.
MIN_RATE = 0.1
REACH = float(np.max(np.linalg.norm(robot.sphere_offsets()[1:] - robot.sphere_offsets()[0], axis=1)))


@dataclass(frozen=True)
class GaitParams:
    """How a robot chooses its flips. Defaults are the adopted policy."""

    policy: str = "lookahead"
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
    measure: str = "sphere"
    max_flips: int = 200

    def __post_init__(self):
        if self.policy not in POLICIES:
            raise ValueError(f"unknown policy {self.policy!r}; choose one of {', '.join(POLICIES)}")
        if self.measure not in MEASURES:
            raise ValueError(f"unknown measure {self.measure!r}; choose one of {', '.join(MEASURES)}")
        if self.joints not in JOINTS:
            raise ValueError(f"unknown joints {self.joints!r}; choose one of {', '.join(JOINTS)}")
        if int(self.directions) != self.directions or self.directions < 2:
            raise ValueError(f"directions must be an integer >= 2, got {self.directions!r}")
        for name in ("max_angle", "sample_angle", "margin", "contact_tol"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be positive and finite, got {v!r}")
        if int(self.max_flips) != self.max_flips or self.max_flips < 1:
            raise ValueError(f"max_flips must be an integer >= 1, got {self.max_flips!r}")

    def joint_dirs(self) -> np.ndarray:
        """Candidate directions (m, 2) in (d roll, d hinge)."""
        if self.joints == "hinge":
            return np.array([[0.0, 1.0], [0.0, -1.0]])
        phi = 2 * np.pi * np.arange(self.directions) / self.directions
        return np.stack([np.sin(phi), np.cos(phi)], axis=1)


class Obstacles:
    """What a climbing robot can touch: the environment and joined robots' spheres."""

    def __init__(self, env: Environment, spheres: np.ndarray | None = None, owners: np.ndarray | None = None):
        """Args: env; spheres (m, 3) joined sphere centers; owners (m, 2) their (robot, sphere) ids."""
        self.env = env
        self.spheres = np.zeros((0, 3)) if spheres is None else np.asarray(spheres, dtype=float).reshape(-1, 3)
        self.owners = np.zeros((0, 2), dtype=int) if owners is None else np.asarray(owners, dtype=int).reshape(-1, 2)
        self.tree = cKDTree(self.spheres) if len(self.spheres) else None

    def near(self, point: np.ndarray, radius: float) -> np.ndarray:
        """Indices of joined spheres within ``radius`` of ``point``."""
        if self.tree is None:
            return np.zeros(0, dtype=int)
        return np.asarray(self.tree.query_ball_point(point, radius), dtype=int)

    def clearance(self, centers: np.ndarray, idx: np.ndarray) -> np.ndarray:
        """Gap (...,) between robot spheres at ``centers`` (..., 3) and the nearest obstacle."""
        g = self.env.sdf(centers) - robot.SPHERE_RADIUS
        if len(idx):
            sp = self.spheres[idx]
            flat = centers.reshape(-1, 3)
            d2 = (flat * flat).sum(-1)[:, None] + (sp * sp).sum(-1)[None, :] - 2.0 * (flat @ sp.T)
            d = np.sqrt(np.maximum(d2.min(-1), 0.0)) - DIAM
            g = np.minimum(g, d.reshape(centers.shape[:-1]))
        return g

    def partners(self, center: np.ndarray, tol: float) -> list:
        """Everything a robot sphere at ``center`` touches: ``("env" | (r, s), point)`` each."""
        out = []
        if float(self.env.sdf(center)) - robot.SPHERE_RADIUS <= tol:
            out.append(("env", self.env.closest(center)))
        for i in self.near(center, DIAM + tol):
            if float(np.linalg.norm(center - self.spheres[i])) - DIAM <= tol:
                out.append((tuple(int(x) for x in self.owners[i]), 0.5 * (center + self.spheres[i])))
        return out

    def partner(self, center: np.ndarray, tol: float):
        """What a robot sphere at ``center`` touches: ``("env", point)``, ``((r, s), point)`` or None."""
        best, what = tol, None
        g_env = float(self.env.sdf(center)) - robot.SPHERE_RADIUS
        if g_env <= best:
            best, what = g_env, ("env", self.env.closest(center))
        idx = self.near(center, DIAM + tol)
        for i in idx:
            g = float(np.linalg.norm(center - self.spheres[i])) - DIAM
            if g <= best:
                best, what = g, (tuple(int(x) for x in self.owners[i]), 0.5 * (center + self.spheres[i]))
        return what


@dataclass
class Flip:
    """A planned flip: pivot, joint-space direction, travel, and where it lands."""

    pivot: int
    dq: np.ndarray
    angle: float
    lands: int
    pose: Pose
    score: float
    value: float = np.inf
    also: tuple = ()


def find_flips(pose: Pose, k: int, obs: Obstacles, params: GaitParams, refine: bool = True,
               build: bool = True):
    """Every feasible flip about sphere ``k``: one per direction that ends in a new contact.

    A direction is infeasible when a free sphere that touches something at the
    start does not move clear within the first sample (it would push into or
    drag along the surface), or when no contact comes within ``max_angle``.
    With ``refine`` the contact angle is bisected to well below
    ``contact_tol``; without, it is interpolated between the samples on
    either side of the contact (a look-ahead estimate).
    """
    dirs = params.joint_dirs()
    h = params.sample_angle
    s = np.arange(1, int(np.ceil(params.max_angle / h)) + 1) * h
    others = [j for j in range(3) if j != k]
    pivot = pose.p + pose.R @ OFFSETS[k]
    idx = obs.near(pivot, REACH + DIAM + params.contact_tol)
    rs, ps = pose.sphere_rotation(k)[None], pivot[None]
    rel = (OFFSETS[others] - OFFSETS[k])[None]           # the free spheres, relative to the pivot
    roll = pose.q[2 * k] + dirs[:, 0, None] * s[None, :]
    hinge = pose.q[2 * k + 1] + dirs[:, 1, None] * s[None, :]
    pts = path_points(rs, ps, roll[None], hinge[None], THETA[[k]],
                      np.concatenate([rel, -OFFSETS[k][None, None, :]], axis=1))[0]   # (m, ns, 3, 3)
    gj = obs.clearance(pts[:, :, :2, :], idx)            # (m, ns, 2)
    g0 = obs.clearance(pose.spheres()[others], idx)      # (2,)
    gmin = gj.min(axis=-1)                               # (m, ns)
    touch = gmin <= params.contact_tol
    # a sphere resting on something must lift off, not slide or push
    resting = g0 <= LIFT_TOL
    lifts = np.all(~resting | (gj[:, 0, :] - g0 >= MIN_RATE * h), axis=1)
    ok = lifts & (~touch[:, 0]) & touch.any(axis=1)
    first = np.argmax(touch, axis=1)
    # and the landing sphere must come in, not graze the surface
    i = np.maximum(first, 1)
    rows = np.arange(len(dirs))
    ok &= (gmin[rows, i - 1] - gmin[rows, i]) >= MIN_RATE * h
    hang = _hangs(pose, k, pts[:, :, 2, 2], s, lifts & ~touch[:, 0], touch, params) if params.hang else []
    m_ok = np.nonzero(ok)[0]
    if len(m_ok) == 0:
        if not build:
            return np.array([f.pose.spheres() for f in hang]).reshape(-1, 3, 3)
        return hang
    first = first[m_ok]
    hi = s[first]
    d = dirs[m_ok]
    if not refine:  # interpolate the clearance between the last free sample and the first in contact
        g_lo = gmin[m_ok, first - 1] - params.contact_tol
        g_hi = gmin[m_ok, first] - params.contact_tol
        hi = hi - h * (-g_hi) / np.maximum(g_lo - g_hi, 1e-12)
    else:
        lo = s[first - 1]
        for _ in range(10):  # bisection, all directions at once: 6 deg / 2**10 ~ 1e-4 rad
            mid = 0.5 * (lo + hi)
            c = path_points(rs, ps, (pose.q[2 * k] + d[:, 0] * mid)[None], (pose.q[2 * k + 1] + d[:, 1] * mid)[None],
                            THETA[[k]], rel)[0]
            hit = obs.clearance(c, idx).min(axis=-1) <= 0.5 * params.contact_tol
            hi = np.where(hit, mid, hi)
            lo = np.where(hit, lo, mid)
    R, c = _centers_at(pose, k, d, hi)
    gj = obs.clearance(c[:, others, :], idx)  # at the landing
    centers = pivot - np.einsum("mij,j->mi", R, OFFSETS[k])
    if not build:
        sph = centers[:, None, :] + np.einsum("mij,sj->msi", R, OFFSETS)
        return np.concatenate([sph] + [f.pose.spheres()[None] for f in hang], axis=0)
    out = hang
    for i, m in enumerate(m_ok):
        q = pose.q.copy()
        q[2 * k] += d[i, 0] * hi[i]
        q[2 * k + 1] += d[i, 1] * hi[i]
        new = Pose(centers[i], R[i], q)
        lands = others[int(np.argmin(gj[i]))]
        also = tuple(j for jj, j in enumerate(others) if j != lands and gj[i, jj] <= 2 * params.contact_tol)
        out.append(Flip(k, d[i].copy(), float(hi[i]), lands, new, np.inf, also=also))
    return out


def _hangs(pose: Pose, k: int, zc: np.ndarray, s: np.ndarray, free: np.ndarray,
           touch: np.ndarray, params: GaitParams) -> list[Flip]:
    """Flips that touch nothing and end where the robot hangs from its pivot.

    Along a direction whose path meets no contact before it, the robot comes
    to rest at the path's lowest center (its first interior minimum of
    height: where it would hang if the pivot let it swing). Such a flip ends
    with the pivot as the only bond (``lands = -1``). Only flips that lower
    the center by at least 0.1 count: a robot does not stand up on one sphere.
    """
    h = s[1] - s[0]  # zc: (m, ns) the center's height along each path
    out = []
    for m in np.nonzero(free)[0]:
        z = zc[m]
        mins = np.nonzero((z[1:-1] <= z[:-2]) & (z[1:-1] <= z[2:]))[0] + 1
        if len(mins) == 0:
            continue
        i = int(mins[0])
        if touch[m, : i + 2].any() or z[i] > pose.p[2] - 0.1:
            continue
        curv = z[i + 1] - 2 * z[i] + z[i - 1]
        sh = s[i] - 0.5 * h * (z[i + 1] - z[i - 1]) / curv if curv > 1e-12 else s[i]
        d = params.joint_dirs()[m]
        new = pose_after(pose, k, d, float(sh))
        out.append(Flip(k, d.copy(), float(sh), -1, new, np.inf))
    return out


def _centers_at(pose: Pose, k: int, dirs: np.ndarray, s: np.ndarray):
    """Sphere centers (m, 3, 3) after flipping along each ``dirs[i]`` by its own ``s[i]``."""
    rs = pose.sphere_rotation(k)
    ps = pose.p + pose.R @ OFFSETS[k]
    roll = pose.q[2 * k] + dirs[:, 0] * s
    hinge = pose.q[2 * k + 1] + dirs[:, 1] * s
    R = rs @ (rot_y(-hinge) @ rot_z(-THETA[k] - roll))
    return R, ps + np.einsum("mij,sj->msi", R, OFFSETS - OFFSETS[k])


def _bonded_after(f: Flip) -> tuple:
    """The spheres bonded after flip ``f``: the pivot, the sphere that landed (if any), and
    the third sphere too when it touches something at the landing (a flat landing sets
    both free spheres down at once)."""
    out = [f.pivot] if f.lands < 0 else [f.pivot, f.lands]
    return tuple(out + [j for j in f.also if j not in out])


def bonded_spheres(pose: Pose, obs: Obstacles, tol: float) -> list[int]:
    """Spheres of ``pose`` that touch something (candidate pivots)."""
    c = pose.spheres()
    return [k for k in range(3) if obs.partner(c[k], tol) is not None]


def distance(spheres: np.ndarray, goal: np.ndarray, measure: str = "center") -> np.ndarray:
    """How far robots with sphere centers ``spheres`` (..., 3, 3) are from ``goal`` (3,).

    ``center``: from the robot's center (the centroid of its sphere centers);
    ``sphere``: from its sphere nearest the goal (what a robot sensing the
    goal's direction at each sphere would compare).
    """
    if measure == "center":
        return np.linalg.norm(spheres.mean(axis=-2) - goal, axis=-1)
    return np.min(np.linalg.norm(spheres - goal, axis=-1), axis=-1)


def _dist(pose: Pose, goal: np.ndarray, measure: str = "center") -> float:
    return float(distance(pose.spheres(), goal, measure))


def candidates(pose: Pose, bonded, obs: Obstacles, goal: np.ndarray, params: GaitParams,
               best_so_far: float = np.inf) -> list[Flip]:
    """All feasible flips from ``pose``, each scored; ``value`` holds the policy's look-ahead.

    With ``params.lazy`` the second flip is looked at only when no single flip
    makes progress over ``best_so_far``.
    """
    flips = [f for k in bonded for f in find_flips(pose, k, obs, params)]
    for f in flips:
        f.score = _dist(f.pose, goal, params.measure)
        f.value = f.score
    if params.lazy and flips and progresses(min(f.score for f in flips), best_so_far, params.margin):
        return flips
    if params.policy == "lookahead" and flips:
        from .lookahead import best_distances

        order = sorted(range(len(flips)), key=lambda i: flips[i].score)[: params.beam]
        pairs = [(flips[i].pose, k) for i in order for k in _bonded_after(flips[i])]
        owner = [i for i in order for _ in _bonded_after(flips[i])]
        for i, d in zip(owner, best_distances(pairs, obs, goal, params)):
            flips[i].value = min(flips[i].value, float(d))
    return flips


def progresses(d_new: float, d_best: float, margin: float) -> bool:
    """Whether reaching distance ``d_new`` from the goal is progress over ``d_best``.

    Progress is measured on the squared distance: it must fall by at least
    ``2 * margin * STEP`` (STEP = 2 ARM, a flat-ground flip). Near the goal
    this asks for about ``margin * STEP / d`` of distance, so a goal far away
    (a chain's, 600 below) still draws a robot along a surface that only
    slowly brings it closer, while near a goal wiggles of a few hundredths
    do not count.
    """
    return d_new * d_new < d_best * d_best - 2.0 * margin * STEP


def pose_key(pose: Pose, tol: float = 0.1) -> tuple:
    """A pose's cell: center and plane normal rounded to ``tol`` (to tell a return to a visited pose)."""
    return tuple(np.round(pose.p / tol).astype(int)) + tuple(np.round(pose.normal() / tol).astype(int))


def choose(pose: Pose, bonded, obs: Obstacles, goal: np.ndarray, params: GaitParams,
           best_so_far: float, last_pivot: int | None = None, visited=None):
    """The next flip, or the reason to stop: returns ``(flip | None, reason | None)``.

    Reasons: ``reversal`` and ``stuck``. ``reversal`` means the best next step
    would take the robot back: no candidate gets closer to the goal than
    ``best_so_far`` by ``margin``, or the best candidate lands on a pose the
    robot has already been in (``visited``, a set of ``pose_key``); for the
    naive policy, the same sphere comes up as pivot twice in a row. ``stuck``
    means no feasible candidate at all.
    """
    goal = np.asarray(goal, dtype=float)
    if params.policy == "naive":
        c = pose.spheres()
        k = min(bonded, key=lambda j: float(np.linalg.norm(c[j] - goal)))
        if last_pivot is not None and k == last_pivot:
            return None, "reversal"
        flips = find_flips(pose, k, obs, params)
        if not flips:
            return None, "stuck"
        for f in flips:
            f.score = f.value = _dist(f.pose, goal, params.measure)
        return min(flips, key=lambda f: f.score), None
    flips = candidates(pose, bonded, obs, goal, params, best_so_far)
    if not flips:
        return None, "stuck"
    best = min(flips, key=lambda f: (f.value, f.score))
    if not progresses(best.value, best_so_far, params.margin):
        return None, "reversal"
    if visited is not None and pose_key(best.pose) in visited:
        return None, "reversal"
    return best, None


def search(pose: Pose, bonded, obs: Obstacles, goal: np.ndarray, params: GaitParams) -> tuple[list[Flip], float]:
    """Best-first search over flip sequences on the collision-only model.

    Expands up to ``params.search_nodes`` poses, nearest the goal first,
    each by all its feasible flips (about the pivot and the sphere that
    landed); poses already seen (center within 0.05, same plane normal within
    0.05) are not expanded again. Returns the flip sequence to the reached
    pose nearest the goal, and that pose's distance.
    """
    import heapq

    goal = np.asarray(goal, dtype=float)

    def key(p: Pose):
        return tuple(np.round(p.p / 0.05).astype(int)) + tuple(np.round(p.normal() / 0.05).astype(int))

    start_d = _dist(pose, goal, params.measure)
    heap = [(start_d, 0, pose, tuple(bonded), None)]
    nodes = {0: (None, None)}  # id -> (parent id, flip)
    seen = {key(pose)}
    best_id, best_d, counter, expanded = 0, start_d, 1, 0
    while heap and expanded < params.search_nodes:
        d, nid, p, piv, _ = heapq.heappop(heap)
        expanded += 1
        for k in piv:
            for f in find_flips(p, k, obs, params):
                kk = key(f.pose)
                if kk in seen:
                    continue
                seen.add(kk)
                f.score = f.value = _dist(f.pose, goal, params.measure)
                nodes[counter] = (nid, f)
                if f.score < best_d:
                    best_id, best_d = counter, f.score
                heapq.heappush(heap, (f.score, counter, f.pose, _bonded_after(f), None))
                counter += 1
    path = []
    nid = best_id
    while nid:
        parent, f = nodes[nid]
        path.append(f)
        nid = parent
    return path[::-1], best_d
