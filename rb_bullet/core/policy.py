"""The climbing policy (Algorithm 1), engine-free: which flip a robot takes next, or why it stops.

Policies:

* ``lookahead`` (default): every feasible candidate is scored by the
  robot's distance to the goal after it, and, looking one flip further
  (only when no single flip makes progress, with ``lazy``, the default), by
  the best distance reachable in two flips (``best_distances``). The robot
  takes the candidate with the best two-flip score; it stops with
  ``reversal`` when no candidate brings it closer than its best distance so
  far (``progresses``), or its best next step would return it to a pose it
  has been in: its best next step would take it back.
* ``greedy``: the same with a one-flip horizon.
* ``naive``: the paper's literal reading: pivot on the bonded sphere closest
  to the goal; stop when the same sphere comes up as pivot twice in a row.
* ``search``: a best-first search over flip sequences (``search``); the
  robot takes the first flip of the sequence to the reached pose nearest the
  goal, and stops as ``lookahead`` does, on that pose's distance.

``joints="hinge"`` restricts directions to the pure hinge (roll locked): the
1-DOF baseline. Where each candidate lands is predicted by ``core.flips``.
"""
from __future__ import annotations

import inspect
from functools import lru_cache

import numpy as np

from .config import GaitParams
from .flips import Flip, Obstacles, Sweep, distance, find_flips, find_flips_many
from .kinematics import OFFSETS, Pose
from .registry import POLICIES, STOP_RULES
from .robot import STEP


def _bonded_after(f: Flip) -> tuple:
    """The spheres bonded after flip ``f``.

    The pivot, the sphere that landed (if any), and the third sphere too when
    it touches something at the landing (a flat landing sets both free
    spheres down at once).
    """
    out = [f.pivot] if f.lands < 0 else [f.pivot, f.lands]
    return tuple(out + [j for j in f.also if j not in out])


def _dist(pose: Pose, goal: np.ndarray, measure: str = "center") -> float:
    return float(distance(pose.spheres(), goal, measure))


def candidates(pose: Pose, bonded, obs: Obstacles, goal: np.ndarray, params: GaitParams,
               best_so_far: float = np.inf, ahead: bool | None = None) -> list[Flip]:
    """All feasible flips from ``pose``, each scored; ``value`` holds the policy's look-ahead.

    ``ahead``: look a second flip ahead (default: when ``params.policy`` is
    ``lookahead``). With ``params.lazy`` the second flip is looked at only when
    no single flip makes progress over ``best_so_far``.
    """
    flips = find_flips_many([(pose, k) for k in bonded], obs, params)
    if not params.perch:
        flips = [f for f in flips if not astride(f, obs, params.contact_tol)]
    if flips:
        scores = distance(np.stack([f.pose.spheres() for f in flips]), goal, params.measure)
        for f, d in zip(flips, scores.tolist()):
            f.score = f.value = d
    if params.lazy and flips and progresses(min(f.score for f in flips), best_so_far, params.margin):
        return flips
    if (params.policy == "lookahead" if ahead is None else ahead) and flips:
        order = sorted(range(len(flips)), key=lambda i: flips[i].score)[: params.beam]
        pairs = [(flips[i].pose, k) for i in order for k in _bonded_after(flips[i])]
        owner = [i for i in order for _ in _bonded_after(flips[i])]
        for i, d in zip(owner, best_distances(pairs, obs, goal, params)):
            flips[i].value = min(flips[i].value, float(d))
    return flips


def astride(f: Flip, obs: Obstacles, tol: float) -> bool:
    """Whether flip ``f`` ends with the robot astride one sphere of the structure.

    Astride: two or more of its spheres touch, and all they touch is one and
    the same joined sphere (the reading ``perch``; a robot balanced upright on
    a peer's sphere, bonded to it on both sides).
    """
    spheres = f.pose.spheres()
    touching = [obs.partners(spheres[j], tol) for j in _bonded_after(f)]
    if sum(1 for t in touching if t) < 2:
        return False
    what = {w for t in touching for w, _ in t}
    return len(what) == 1 and "env" not in what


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

    Asks the climbing policy registered as ``params.policy``
    (``core.registry.POLICIES``); the bundled ones are below.

    Reasons: ``reversal`` and ``stuck``. ``reversal`` means the best next step
    would take the robot back: no candidate gets closer to the goal than
    ``best_so_far`` by ``margin`` (``params.reversal == "progress"``, the
    default; not asked with ``"undo"``), or the best candidate lands on a pose
    the robot has already been in (``visited``, a set of ``pose_key``); for the
    naive policy, the same sphere comes up as pivot twice in a row. ``stuck``
    means no feasible candidate at all.
    """
    policy = POLICIES.get(params.policy)
    return policy(pose, bonded, obs, np.asarray(goal, dtype=float), params, best_so_far, last_pivot, visited)


def stop_or_go(best: Flip, best_so_far: float, params: GaitParams, visited=None, pose: Pose | None = None,
               goal: np.ndarray | None = None):
    """Algorithm 1's stop rule for a chosen ``best`` flip from ``pose``: ``(best, None)``, or ``(None, "reversal")``.

    Asks the stop rule registered as ``params.reversal`` (``core.registry.STOP_RULES``).
    """
    rule = STOP_RULES.get(params.reversal)
    where = {"pose": pose, "goal": goal} if _sees_pose(rule) else {}   # a rule of four arguments still works
    if rule(best, best_so_far, params, visited, **where):
        return None, "reversal"
    return best, None


@lru_cache(maxsize=None)
def _sees_pose(rule) -> bool:
    """Whether a stop rule takes the robot's ``pose`` and ``goal`` (the keywords, or ``**kw``)."""
    ps = inspect.signature(rule).parameters.values()
    return any(p.kind is p.VAR_KEYWORD for p in ps) or {"pose", "goal"} <= {p.name for p in ps}


def _returns(best: Flip, visited) -> bool:
    return visited is not None and pose_key(best.pose) in visited


@STOP_RULES.register("progress")
def no_progress(best: Flip, best_so_far: float, params: GaitParams, visited=None, pose=None, goal=None) -> bool:
    """The best step gets no closer than the best so far (by ``params.margin``), or returns to a visited pose."""
    return not progresses(best.value, best_so_far, params.margin) or _returns(best, visited)


@STOP_RULES.register("undo")
def undoes(best: Flip, best_so_far: float, params: GaitParams, visited=None, pose=None, goal=None) -> bool:
    """The literal reversal of Algorithm 1: the best step, closer or not, returns to a pose the robot has been in."""
    return _returns(best, visited)


@STOP_RULES.register("nearest")
def same_nearest(best: Flip, best_so_far: float, params: GaitParams, visited=None, pose=None, goal=None) -> bool:
    """Algorithm 1's test word for word: the sphere nearest the goal after the best step is the one nearest now.

    The robot senses the goal's direction at its spheres; the step's direction
    is "the sphere nearest the goal". When the best next step would leave that
    the same sphere (``next_move_direction == last_move_direction``), the robot
    stops. A return to a visited pose stops it too. Needs ``pose`` (the robot's
    pose now) and ``goal``; without them only the return is asked.
    """
    if _returns(best, visited):
        return True
    if pose is None or goal is None:
        return False
    g = np.asarray(goal, dtype=float)
    now = int(np.argmin(np.linalg.norm(pose.spheres() - g, axis=1)))
    return now == int(np.argmin(np.linalg.norm(best.pose.spheres() - g, axis=1)))


def _scored(pose: Pose, bonded, obs: Obstacles, goal: np.ndarray, params: GaitParams, best_so_far: float,
            visited, ahead: bool):
    flips = candidates(pose, bonded, obs, goal, params, best_so_far, ahead=ahead)
    if not flips:
        return None, "stuck"
    return stop_or_go(min(flips, key=lambda f: (f.value, f.score)), best_so_far, params, visited, pose, goal)


@POLICIES.register("lookahead")
def lookahead(pose: Pose, bonded, obs: Obstacles, goal: np.ndarray, params: GaitParams, best_so_far: float,
              last_pivot: int | None = None, visited=None):
    """Every feasible flip scored, the second flip looked at when one makes no progress (``candidates``)."""
    return _scored(pose, bonded, obs, goal, params, best_so_far, visited, ahead=True)


@POLICIES.register("greedy")
def greedy(pose: Pose, bonded, obs: Obstacles, goal: np.ndarray, params: GaitParams, best_so_far: float,
           last_pivot: int | None = None, visited=None):
    """As ``lookahead``, with a one-flip horizon."""
    return _scored(pose, bonded, obs, goal, params, best_so_far, visited, ahead=False)


@POLICIES.register("naive")
def naive(pose: Pose, bonded, obs: Obstacles, goal: np.ndarray, params: GaitParams, best_so_far: float,
          last_pivot: int | None = None, visited=None):
    """The paper's literal reading: pivot on the bonded sphere nearest the goal; stop on the same pivot twice."""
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


@POLICIES.register("search")
def search_policy(pose: Pose, bonded, obs: Obstacles, goal: np.ndarray, params: GaitParams, best_so_far: float,
                  last_pivot: int | None = None, visited=None):
    """The first flip of the best-first search's way to the reached pose nearest the goal (``search``)."""
    path, d = search(pose, bonded, obs, goal, params)
    if not path:  # no reachable pose nearer the goal than this one, or no feasible flip at all
        return None, "reversal" if find_flips_many([(pose, k) for k in bonded], obs, params) else "stuck"
    best = path[0]
    best.value = d
    return stop_or_go(best, best_so_far, params, visited, pose, goal)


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
        return pose_key(p, tol=0.05)

    start_d = _dist(pose, goal, params.measure)
    heap = [(start_d, 0, pose, tuple(bonded), None)]
    nodes = {0: (None, None)}  # id -> (parent id, flip)
    seen = {key(pose)}
    best_id, best_d, counter, expanded = 0, start_d, 1, 0
    while heap and expanded < params.search_nodes:
        d, nid, p, piv, _ = heapq.heappop(heap)
        expanded += 1
        for f in find_flips_many([(p, k) for k in piv], obs, params):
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


def best_distances(pairs, obs, goal: np.ndarray, params) -> np.ndarray:
    """Best reachable distance to ``goal`` after one flip, per pair: the look-ahead's second flip.

    Many ``(pose, pivot)`` pairs at once, with the same feasibility rules as
    ``flips.find_flips`` (resting spheres must lift off, landings must come
    in, a path that touches nothing may end hanging; both from one
    ``flips.Sweep``) but without refining the contact angle: the contact is
    interpolated between samples, which is all a score needs.

    Args:
        pairs: list of ``(pose, k)``: a pose and the bonded sphere to pivot on.
        obs: ``flips.Obstacles``.
        goal: (3,) in sphere radii.
        params: ``config.GaitParams``.

    Returns:
        (len(pairs),) distances (``inf`` where no flip is feasible).
    """
    B = len(pairs)
    if B == 0:
        return np.zeros(0)
    sw = Sweep(pairs, obs, params)
    s, h = sw.s, sw.h
    rows = np.repeat(np.arange(B), len(sw.dirs))
    dq = np.tile(sw.dirs, (B, 1))
    allrel = np.broadcast_to(OFFSETS[None] - OFFSETS[sw.ks][:, None, :], (B, 3, 3))[rows]
    # contact angle interpolated between the samples either side of it
    i = np.maximum(sw.first, 1)
    sc = s[i] - h * (params.contact_tol - sw.g_hi) / np.maximum(sw.g_lo - sw.g_hi, 1e-12)
    sc = np.clip(sc, 0.0, s[-1])
    ent = sw.entries(rows, dq)
    sph = ent.points(sc.ravel(), allrel).reshape(B, -1, 3, 3)
    d = np.where(sw.lands, distance(sph, goal, params.measure), np.inf)
    if params.hang:
        hang, sa = sw.hang_angles(refine=False)
        sh = ent.points(sa.ravel(), allrel).reshape(B, -1, 3, 3)
        d = np.minimum(d, np.where(hang, distance(sh, goal, params.measure), np.inf))
    return d.min(axis=1)
