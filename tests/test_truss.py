"""The truss FEM against hand statics.

Tolerances: relative 1e-6 of the structure's total weight (or of the value
checked) unless a comment says otherwise. Forces are in sphere weights, so a
robot weighs 3.
"""

import numpy as np
import pytest

from rb_bullet.core import truss_solver
from rb_bullet.core.kinematics import flat_pose
from rb_bullet.core.robot import ARM
from rb_bullet.core.structure import Structure, bond_touching
from rb_bullet.core.truss import StructureError, TrussParams, solve

RTOL = 1e-6
UP = np.array([0.0, 0.0, 1.0])
RESULT_FIELDS = ("sensed_force", "arm_axial", "arm_shear", "arm_bending", "arm_torsion",
                 "bond_axial", "bond_shear", "bond_bending", "bond_torsion", "bond_force",
                 "bond_moment", "bond_stress", "env_reaction", "displacements", "node_displacements")


@pytest.fixture(autouse=True, params=["iterative", "direct"])
def solver(request, monkeypatch):
    """Every test here runs twice: CG at every size, and the direct solve alone.

    (CG runs even where the solver would take the direct shortcut for a small structure.)
    """
    monkeypatch.setattr(truss_solver, "DIRECT_BELOW", 0 if request.param == "iterative" else 10**9)
    return request.param


def assert_same_result(r, q, rtol=RTOL):
    """Two results of one structure agree field by field.

    To rtol of the total weight (forces, moments, stresses) or of the largest
    value (displacements); values that are 0 in exact arithmetic come out as
    rounding noise of either sign.
    """
    weight = 3.0 * (len(q.sensed_force) - len(q.floating))
    for name in RESULT_FIELDS:
        a, b = getattr(r, name), getattr(q, name)
        scale = np.abs(b).max(initial=0) if "displacements" in name else max(np.abs(b).max(initial=0), weight)
        np.testing.assert_allclose(a, b, rtol=rtol, atol=rtol * scale, err_msg=name)
    assert r.floating == q.floating and r.peak_stress == pytest.approx(q.peak_stress, rel=rtol)


def flat_spheres(center, yaw: float = 0.0) -> np.ndarray:
    """Sphere centers (3, 3) of a robot lying flat at ``center``, turned by ``yaw`` about +z."""
    return flat_pose(center[:2], yaw, center[2]).spheres()


def vertical_spheres(center) -> np.ndarray:
    """A robot standing in the x-z plane: sphere 0 below the center, 1 up-right (+x), 2 up-left."""
    ang = np.radians([-90.0, 30.0, 150.0])
    return np.asarray(center, float) + ARM * np.stack([np.cos(ang), np.zeros(3), np.sin(ang)], 1)


def column(n: int) -> Structure:
    """N standing robots; robot i+1's bottom sphere rests on a top sphere of robot i (sides alternate)."""
    s = Structure()
    center = np.array([0.0, 0.0, 1.0 + ARM])
    for i in range(n):
        s.add_robot(center, vertical_spheres(center))
        if i == 0:
            s.add_bond((0, 0), None, (0.0, 0.0, 0.0))
        else:
            below = 1 + (i - 1) % 2
            top = s.spheres[i - 1, below]
            s.add_bond((i, 0), (i - 1, below), top + UP)
        nxt = s.spheres[i, 1 + i % 2] + 2 * UP  # next robot's bottom sphere
        center = nxt + ARM * UP
    return s


def cantilever(n: int, z: float = 5.0) -> Structure:
    """N flat robots reaching along +x from a wall at x = 0; only robot 0's sphere 0 bonds to the wall."""
    s = Structure()
    center = np.array([1.0 + ARM, 0.0, z])
    for i in range(n):
        s.add_robot(center, flat_spheres(center, np.pi))  # sphere 0 points to -x
        # next robot's sphere 0 touches this robot's sphere 2 (+y) or 1 (-y), alternately
        reach = s.spheres[i, 2 if i % 2 == 0 else 1]
        center = reach + [2.0 + ARM, 0.0, 0.0]
    s.add_bond((0, 0), None, (0.0, 0.0, z))
    bond_touching(s)
    return s


def random_pile(rng: np.random.Generator, layers: int = 4, sites: int = 6) -> Structure:
    """Flat robots in layers on a honeycomb; touching spheres bond; the ground layer bonds to z = 0.

    Upper robots sit on a robot below or beside a robot of their own layer,
    so some hang off the side and some may float.
    """
    d = 2.0 + 2.0 * ARM
    a1, a2 = d * np.array([1.5, np.sqrt(3) / 2]), d * np.array([0.0, np.sqrt(3)])
    ij = np.array([(i, j) for i in range(-2, 3) for j in range(-2, 3)])
    base = ij[:, :1] * a1 + ij[:, 1:] * a2
    xy = np.concatenate([base, base + [d, 0.0]])
    yaw = np.repeat([0.0, np.pi / 3], len(base))
    near = np.linalg.norm(xy[:, None] - xy[None], axis=2) < d + 1e-9   # self and honeycomb neighbours
    s = Structure()
    occupied = np.zeros(len(xy), dtype=bool)
    occupied[rng.choice(len(xy), size=sites, replace=False)] = True
    for layer in range(layers):
        for site in np.flatnonzero(occupied):
            c = (*xy[site], 1.0 + 2.0 * layer)
            s.add_robot(c, flat_spheres(c, yaw[site]))
        candidates = np.flatnonzero(near[occupied].any(axis=0))
        occupied = np.zeros(len(xy), dtype=bool)
        occupied[rng.choice(candidates, size=min(sites, len(candidates)), replace=False)] = True
    bond_touching(s, ground_z=0.0)
    return s


@pytest.mark.parametrize("seed", range(5))
def test_env_reactions_carry_the_whole_weight(seed):
    s = random_pile(np.random.default_rng(seed))
    r = solve(s)
    grounded = s.connected_to_env()
    weight = 3.0 * grounded.sum()
    np.testing.assert_allclose(r.env_reaction, weight * UP, rtol=0, atol=RTOL * weight)
    assert r.floating == tuple(np.flatnonzero(~grounded))
    assert np.all(np.isfinite(r.sensed_force)) and np.all(r.sensed_force[grounded] > 0)
    assert np.all(r.sensed_force[~grounded] == 0)


def test_column_bonds_carry_the_weight_above():
    n = 6
    s = column(n)
    r = solve(s)
    weight = 3.0 * n
    # bond 0: robot 0 on the ground; bond i: robot i on robot i-1. Axis points down
    # (from sphere a to what holds it), so the compressive axial force is negative.
    above = 3.0 * (n - np.arange(n))
    np.testing.assert_allclose(r.bond_axial, -above, rtol=0, atol=RTOL * weight)
    np.testing.assert_allclose(r.bond_force, above[:, None] * UP, rtol=0, atol=RTOL * weight)
    np.testing.assert_allclose(r.bond_shear, 0.0, atol=RTOL * weight)
    np.testing.assert_allclose(r.env_reaction, weight * UP, atol=RTOL * weight)
    assert r.sensed_force[0] > r.sensed_force[-1] > 0
    assert r.arm_axial[0, 0] < 0  # the bottom robot's lower arm is in compression
    assert r.peak_stress == pytest.approx(r.bond_stress[0]) and r.floating == ()


def test_column_statics_do_not_depend_on_stiffness():
    # a statically determinate quantity: any positive stiffnesses give it
    r = solve(column(4), TrussParams(k_arm=1e7, k_bond=3e11, tet_radius=0.4))
    np.testing.assert_allclose(r.bond_axial, [-12, -9, -6, -3], rtol=RTOL)


def test_cantilever_root_moment_is_weight_times_lever_arm():
    s = cantilever(5)
    r = solve(s)
    root = [i for i, b in enumerate(s.bonds) if b.b is None]
    assert len(root) == 1 and len(s.robot_bonds()) == 4
    root = root[0]
    weight = 3.0 * s.n_robots
    p = np.array(s.bonds[root].point)
    lever = s.spheres.reshape(-1, 3) - p
    # the wall's moment about the contact point balances that of the weights
    expected = -np.cross(lever, -UP).sum(axis=0)
    scale = np.abs(expected).max()
    np.testing.assert_allclose(r.bond_moment[root], expected, rtol=0, atol=RTOL * scale)
    # axis -x (sphere -> wall): bending = sum of weight x horizontal lever arm
    assert r.bond_bending[root] == pytest.approx(lever[:, 0].sum(), rel=RTOL)
    assert r.bond_torsion[root] == pytest.approx(-lever[:, 1].sum(), abs=RTOL * scale)
    assert r.bond_shear[root] == pytest.approx(weight, rel=RTOL)
    assert r.bond_axial[root] == pytest.approx(0.0, abs=RTOL * weight)
    # the root carries the largest moment, and the stress is highest there
    assert r.bond_bending[root] == r.bond_bending.max() and r.peak_stress == r.bond_stress[root]


def test_bond_values_do_not_depend_on_which_sphere_is_a():
    s = cantilever(3)
    flipped = Structure()
    for c, sp in zip(s.centers, s.spheres):
        flipped.add_robot(c, sp)
    for b in s.bonds:
        flipped.add_bond(b.b, b.a, b.point) if b.b is not None else flipped.add_bond(b.a, None, b.point)
    r, q = solve(s), solve(flipped)
    for name in ("bond_axial", "bond_shear", "bond_bending", "bond_torsion", "bond_stress"):
        np.testing.assert_allclose(getattr(q, name), getattr(r, name), rtol=RTOL, atol=RTOL * 9, err_msg=name)
    robot = [i for i, b in enumerate(s.bonds) if b.b is not None]
    np.testing.assert_allclose(q.bond_force[robot], -r.bond_force[robot], atol=RTOL * 9)


def test_half_turn_symmetric_structure_gives_symmetric_forces():
    # Two ground robots turned 180 degrees about the vertical axis x = y = 0 of one another, touching
    # at the origin, each on the ground under its two outer spheres only. The node tetrahedra are
    # symmetric under this half turn (not under a mirror), so the forces match exactly.
    s = Structure()
    s.add_robot((-1 - ARM, 0, 1), flat_spheres((-1 - ARM, 0, 1), 0.0))
    s.add_robot((1 + ARM, 0, 1), flat_spheres((1 + ARM, 0, 1), np.pi / 3))
    np.testing.assert_allclose(s.spheres[1][[1, 2, 0]] * [-1, -1, 1], s.spheres[0], atol=1e-12)
    s.add_bond((0, 0), (1, 1), (0, 0, 1))
    for rid, k in ((0, 1), (0, 2), (1, 0), (1, 2)):
        s.add_bond((rid, k), None, (*s.spheres[rid, k, :2], 0.0))
    r = solve(s)
    assert r.sensed_force[0] == pytest.approx(r.sensed_force[1], rel=RTOL)
    for name in ("arm_axial", "arm_shear", "arm_bending", "arm_torsion"):
        v = getattr(r, name)
        np.testing.assert_allclose(v[1][[1, 2, 0]], v[0], rtol=RTOL, atol=RTOL * 6, err_msg=name)
    # env bonds 1, 2 (robot 0) mirror 4, 3 (robot 1)
    np.testing.assert_allclose(r.bond_stress[[1, 2]], r.bond_stress[[4, 3]], rtol=RTOL)
    np.testing.assert_allclose(r.bond_force[[1, 2]], r.bond_force[[4, 3]] * [-1, -1, 1], atol=RTOL * 6)
    np.testing.assert_allclose(r.env_reaction, 6 * UP, atol=RTOL * 6)
    # the half turn maps the middle bond's force F to -F, so it has no vertical part
    assert r.bond_force[0, 2] == pytest.approx(0.0, abs=RTOL * 6)


def test_doubling_every_load_doubles_every_force():
    s = random_pile(np.random.default_rng(7))
    r1, r2 = solve(s), solve(s, TrussParams(node_load=0.5))
    for name in ("sensed_force", "arm_axial", "arm_shear", "arm_bending", "arm_torsion",
                 "bond_axial", "bond_shear", "bond_bending", "bond_torsion", "bond_stress",
                 "env_reaction", "displacements"):
        a, b = getattr(r1, name), getattr(r2, name)
        np.testing.assert_allclose(b, 2 * a, rtol=RTOL, atol=RTOL * np.abs(a).max(), err_msg=name)
    assert r2.peak_stress == pytest.approx(2 * r1.peak_stress, rel=RTOL)
    # only gravity's direction counts
    r3 = solve(s, TrussParams(gravity=(0, 0, -9.81)))
    np.testing.assert_allclose(r3.sensed_force, r1.sensed_force, rtol=RTOL)


def test_sensed_force_and_stress_follow_their_definitions():
    s = cantilever(3)
    p = TrussParams(moment_unit=2.0, contact_radius=0.4)
    r = solve(s, p)
    np.testing.assert_allclose(r.sensed_force, (np.abs(r.arm_axial) + r.arm_bending / 2.0).mean(axis=1))
    a = 0.4
    area, inertia, polar = np.pi * a ** 2, np.pi * a ** 4 / 4, np.pi * a ** 4 / 2
    sigma = np.abs(r.bond_axial) / area + r.bond_bending * a / inertia
    tau = r.bond_shear / area + np.abs(r.bond_torsion) * a / polar
    np.testing.assert_allclose(r.bond_stress, np.sqrt(sigma ** 2 + 3 * tau ** 2))
    # sphere 0 of the last robot carries the load of the other two through the arms; the arms
    # of an unbonded sphere carry exactly its own weight (1) and its moment about the center
    last = s.n_robots - 1
    free = [k for k in range(3) if not any((last, k) in (b.a, b.b) for b in s.bonds)]
    for k in free:
        lever = s.spheres[last, k] - s.centers[last]
        arm_dir = lever / ARM
        assert abs(r.arm_axial[last, k]) == pytest.approx(abs(arm_dir @ UP), abs=RTOL)
        assert r.arm_bending[last, k] == pytest.approx(np.linalg.norm(np.cross(lever, -UP)), rel=RTOL)


def test_floating_robots_are_reported_not_nan():
    s = column(2)
    s.add_robot((30, 0, 5), flat_spheres((30, 0, 5)))
    s.add_robot((30 + 2 + 2 * ARM, 0, 5), flat_spheres((30 + 2 + 2 * ARM, 0, 5), np.pi / 3))
    bond_touching(s)  # the two far robots bond to each other only
    r = solve(s)
    assert r.floating == (2, 3)
    np.testing.assert_array_equal(r.sensed_force[2:], 0.0)
    np.testing.assert_array_equal(r.bond_stress[-1], 0.0)
    np.testing.assert_allclose(r.env_reaction, 6 * UP, atol=RTOL * 6)
    np.testing.assert_allclose(r.bond_axial[:2], [-6, -3], rtol=RTOL)
    with pytest.raises(StructureError, match=r"robots \[2, 3\] have no load path"):
        solve(s, strict=True)
    # the system solved: 4 tetrahedra x 4 nodes x 3 components per grounded robot, the floating ones left out
    assert r.unknowns == 48 * 2
    assert solve(column(3), method="direct").unknowns == 48 * 3


def test_empty_and_ungrounded_structures():
    r = solve(Structure())
    assert r.sensed_force.shape == (0,) and r.bond_stress.shape == (0,) and r.peak_stress == 0.0
    np.testing.assert_array_equal(r.env_reaction, 0.0)
    s = Structure()
    s.add_robot((0, 0, 1), flat_spheres((0, 0, 1)))
    r = solve(s)
    assert r.floating == (0,) and r.sensed_force.tolist() == [0.0] and r.unknowns == 0
    with pytest.raises(StructureError, match=r"robots \[0\]"):
        solve(s, strict=True)


def test_degenerate_contact_is_an_error():
    s = Structure()
    s.add_robot((0, 0, 1), flat_spheres((0, 0, 1)))
    s.add_bond((0, 0), None, s.spheres[0, 0])  # contact point at the sphere's center
    with pytest.raises(StructureError, match=r"bond 0 .*coincide"):
        solve(s)


def test_singular_or_inaccurate_solves_are_errors(monkeypatch):
    from scipy.sparse import csc_matrix
    with pytest.raises(StructureError, match="singular stiffness matrix"):
        truss_solver._factor_solve(csc_matrix((6, 6)), np.ones(6))

    class Garbage:  # a factorization whose solution does not solve K u = f
        def solve(self, f):
            return np.ones_like(f)
    monkeypatch.setattr(truss_solver, "splu", lambda *a, **k: Garbage())
    for method in ("auto", "direct"):  # garbage in CG's coarse level too: CG fails, falls back
        with pytest.raises(StructureError, match="backward error .* singular or nearly so"):
            solve(column(2), method=method)


@pytest.mark.parametrize("kwargs, match", [
    ({"k_bond": 0.0}, "TrussParams.k_bond must be > 0, got 0"),
    ({"k_sphere": -5e10}, "k_sphere must be > 0"),
    ({"k_arm": float("inf")}, "k_arm must be finite"),
    ({"moment_unit": float("nan")}, "moment_unit must be finite"),
    ({"node_load": True}, "node_load must be a number, got True"),
    ({"contact_radius": "0.5"}, "contact_radius must be a number"),
    ({"tet_radius": 0.6}, "tet_radius must be < 0.5"),
    ({"gravity": (0, 0, 0)}, "gravity must be a finite nonzero 3-vector"),
    ({"gravity": (0, -1)}, "gravity must be a finite nonzero 3-vector"),
    ({"gravity": ("down", 0, 0)}, r"gravity must be a finite nonzero 3-vector, got \('down', 0, 0\)"),
])
def test_bad_params_raise(kwargs, match):
    with pytest.raises(ValueError, match=match):
        TrussParams(**kwargs)


def hand_statics_structures():
    return [column(6), cantilever(5), cantilever(30)] + [random_pile(np.random.default_rng(seed))
                                                        for seed in range(3)]


def test_cg_converges_on_its_own_and_agrees_with_the_direct_solve(monkeypatch, solver):
    if solver == "direct":
        pytest.skip("compares the two")
    structures = hand_statics_structures()
    direct = [solve(s, method="direct") for s in structures]
    for pairs in (False, True):   # coarse aggregates: single tetrahedra, and bonded pairs
        monkeypatch.setattr(truss_solver, "PAIRS_FROM", 0 if pairs else 10**9)

        def no_fallback(*a, **k):
            raise AssertionError("CG fell back to the direct solve")
        with monkeypatch.context() as m:
            m.setattr(truss_solver, "_factor_solve", no_fallback)
            iterative = [solve(s) for s in structures]
        for r, q in zip(iterative, direct):
            assert_same_result(r, q)


def test_node_displacements_average_to_the_tetrahedron_displacements():
    r = solve(cantilever(4))
    assert r.node_displacements.shape == (4, 4, 4, 3)
    np.testing.assert_allclose(r.node_displacements.mean(axis=2), r.displacements, rtol=1e-12, atol=0)
    assert np.abs(r.node_displacements).max() > 0


def test_a_guess_changes_the_iterations_not_the_answer(monkeypatch, solver):
    s_full = random_pile(np.random.default_rng(3))
    n = s_full.n_robots
    grown = Structure()
    for c, sp in zip(s_full.centers, s_full.spheres):
        grown.add_robot(c, sp)
    bond_touching(grown, ground_z=0.0)
    before = Structure()
    for c, sp in zip(s_full.centers[:-1], s_full.spheres[:-1]):
        before.add_robot(c, sp)
    bond_touching(before, ground_z=0.0)
    prev = solve(before)
    iterations = []
    real_pcg = truss_solver._pcg

    def spy(*a, **k):
        x, it = real_pcg(*a, **k)
        iterations.append(it)
        return x, it
    monkeypatch.setattr(truss_solver, "_pcg", spy)
    plain = solve(grown)
    for guess in (prev, prev.node_displacements, prev.displacements, np.zeros((n + 5, 4, 4, 3))):
        assert_same_result(solve(grown, guess=guess), plain)
    exact = solve(grown, guess=plain)          # started at the answer: nothing left to do
    assert_same_result(exact, plain)
    if solver == "iterative":
        assert iterations[-1] == 0 == exact.iterations and iterations[0] == plain.iterations > 0
    else:
        assert iterations == [] and plain.iterations is None


@pytest.mark.parametrize("guess", [np.zeros((3, 4, 3, 3)), np.zeros(5), np.full((2, 4, 3), np.nan), "x"])
def test_bad_guess_raises(guess):
    with pytest.raises(ValueError, match="guess must be"):
        solve(column(2), guess=guess)


def test_bad_method_raises():
    with pytest.raises(ValueError, match='method must be "auto" or "direct"'):
        solve(column(2), method="cg")


def test_cg_that_does_not_converge_falls_back_to_the_direct_solve(monkeypatch):
    s = cantilever(6)
    expected = solve(s, method="direct")
    monkeypatch.setattr(truss_solver, "CG_MAXITER", 1)
    assert_same_result(solve(s), expected)

    def broken(*a, **k):
        raise np.linalg.LinAlgError("not positive definite")
    monkeypatch.setattr(truss_solver, "_TwoLevel", broken)
    assert_same_result(solve(s), expected)


def test_env_nodes_inside_mirror_the_sphere_center_through_the_contact():
    from rb_bullet.core.truss import _connections

    s = column(3)   # robot 0's sphere 0 at (0, 0, 1) rests on the ground at the origin
    env_point = {r: _connections(s, "center", r)[0][-1] for r in ("surface", "inside")}
    np.testing.assert_allclose(env_point["surface"], [0.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(env_point["inside"], [0.0, 0.0, -1.0], atol=1e-12)
    with pytest.raises(ValueError, match="env_nodes"):
        TrussParams(env_nodes="below")


def test_upright_tetrahedron_is_regular_with_a_vertex_up():
    p = TrussParams(tet_radius=0.3, tet_orient="upright")
    x = p.nodes
    np.testing.assert_allclose(np.linalg.norm(x, axis=1), 0.3, rtol=1e-12)       # circumradius
    edges = [np.linalg.norm(x[i] - x[j]) for i in range(4) for j in range(i + 1, 4)]
    np.testing.assert_allclose(edges, 0.3 * np.sqrt(8.0 / 3.0), rtol=1e-12)      # regular: a = R sqrt(8/3)
    np.testing.assert_allclose(x[0], [0.0, 0.0, 0.3], atol=1e-15)
    np.testing.assert_allclose(x[2, 1:], x[3, 1:], atol=1e-15)       # vertices 2 and 3: an edge along x


@pytest.mark.parametrize("change", [{"env_nodes": "inside"}, {"tet_orient": "upright"}, {"tet_radius": 0.1}])
def test_mesh_readings_keep_the_statics(change):
    # statically determinate figures cannot depend on where the nodes sit
    np.testing.assert_allclose(solve(column(4), TrussParams(**change)).bond_axial, [-12, -9, -6, -3], rtol=RTOL)
    s = cantilever(4)
    r, q = solve(s), solve(s, TrussParams(**change))
    root = [i for i, b in enumerate(s.bonds) if b.b is None][0]
    assert q.bond_bending[root] == pytest.approx(r.bond_bending[root], rel=RTOL)
    # an indeterminate pile: the whole weight still reaches the ground, but the bonds share it otherwise
    pile = random_pile(np.random.default_rng(3))
    a, b = solve(pile), solve(pile, TrussParams(**change))
    np.testing.assert_allclose(b.env_reaction, a.env_reaction, rtol=0, atol=1e-8 * a.env_reaction[2])
    assert np.abs(b.bond_axial - a.bond_axial).max() > 1e-6
