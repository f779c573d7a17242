"""The FireAnt3D URDF: in step with ``robot.py``, valid, the same model in three engines.

The generated file equals ``robot.urdf_text()``; its XML inertials and
geometry are valid; PyBullet, yourdfpy and MuJoCo read the same model.

Also measures the joint sign convention the gait relies on: with sphere k
held fixed in the world, a positive ``roll_k`` or ``hinge_k`` angle q turns
the rest of the body by **-q** about the joint's axis through sphere k's
center (the chain runs center -> roll -> knuckle -> hinge -> sphere, so with
the sphere fixed the body moves by the inverse of the joint's rotation).

Lengths in sphere radii, masses in sphere masses, angles in radians.
"""
from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET

import numpy as np
import pybullet
import pytest
import yourdfpy
from pybullet_utils import bullet_client

from rb_bullet.core import robot

URDF = robot.urdf_path()
README = URDF.parent / "README.md"
N_JOINTS = 2 * robot.N_SPHERES

# yourdfpy's collision scene graph calls a trimesh API that trimesh deprecates
pytestmark = pytest.mark.filterwarnings("ignore:.*Scene.dump.*:DeprecationWarning")


# ---------------------------------------------------------------- helpers

def rotation(axis, angle: float) -> np.ndarray:
    """Rotation matrix (3, 3) of ``angle`` (rad) about the unit ``axis`` (Rodrigues)."""
    u = np.asarray(axis, float) / np.linalg.norm(axis)
    k = np.array([[0, -u[2], u[1]], [u[2], 0, -u[0]], [-u[1], u[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * (k @ k)


def _pose_matrix(client, pos, orn) -> np.ndarray:
    t = np.eye(4)
    t[:3, :3] = np.array(client.getMatrixFromQuaternion(orn)).reshape(3, 3)
    t[:3, 3] = pos
    return t


def _base_link_frame(client, body) -> np.ndarray:
    """World pose (4, 4) of the root's URDF link frame (Bullet reports its COM frame)."""
    pos, orn = client.getBasePositionAndOrientation(body)
    lpos, lorn = client.getDynamicsInfo(body, -1)[3:5]
    return _pose_matrix(client, *client.multiplyTransforms(pos, orn, *client.invertTransform(lpos, lorn)))


def _link_frame(client, body, link) -> np.ndarray:
    """World pose (4, 4) of a link's URDF frame: getLinkState indices 4 and 5."""
    st = client.getLinkState(body, link, computeForwardKinematics=True)
    return _pose_matrix(client, st[4], st[5])


def _sphere_centers(client, body) -> np.ndarray:
    """World centers (3, 3) of the spheres (their link frames sit at the centers)."""
    return np.array([client.getLinkState(body, robot.sphere_link(k), computeForwardKinematics=True)[4]
                     for k in range(robot.N_SPHERES)])


@pytest.fixture
def client():
    """A fresh DIRECT client of its own, disconnected after the test."""
    c = bullet_client.BulletClient(connection_mode=pybullet.DIRECT)
    try:
        yield c
    finally:
        c.disconnect()


def _load(client, pos=(0.0, 0.0, 0.0), rpy=(0.0, 0.0, 0.0)) -> int:
    return client.loadURDF(str(URDF), basePosition=pos, baseOrientation=client.getQuaternionFromEuler(rpy),
                           flags=pybullet.URDF_USE_INERTIA_FROM_FILE)


# ---------------------------------------------------------------- the file

def test_checked_in_urdf_equals_generated():
    assert URDF.read_text() == robot.urdf_text(), (
        f"{URDF} differs from rb_bullet.core.robot.urdf_text(); regenerate it with `python -m rb_bullet.core.robot`")


def test_xml_names_inertials_geometry_materials():
    root = ET.parse(URDF).getroot()
    assert root.tag == "robot"
    links = {ln.get("name"): ln for ln in root.findall("link")}
    joints = {j.get("name"): j for j in root.findall("joint")}
    assert sorted(links) == sorted(("center",) + robot.LINK_NAMES)
    assert set(robot.LINK_NAMES) == {f"{n}_{k}" for k in range(3) for n in ("knuckle", "sphere")}
    assert sorted(joints) == sorted(robot.JOINT_NAMES)
    assert set(robot.JOINT_NAMES) == {f"{n}_{k}" for k in range(3) for n in ("roll", "hinge")}
    colors = {m.get("name"): m.find("color") for m in root.findall("material")}

    for name, link in links.items():
        inertial = link.find("inertial")
        assert inertial is not None, name
        mass = float(inertial.find("mass").get("value"))
        assert mass > 0, name
        a = {key: float(v) for key, v in inertial.find("inertia").attrib.items()}
        inertia = np.array([[a["ixx"], a["ixy"], a["ixz"]],
                            [a["ixy"], a["iyy"], a["iyz"]],
                            [a["ixz"], a["iyz"], a["izz"]]])
        principal = np.linalg.eigvalsh(inertia)
        assert principal.min() > 0, f"{name}: inertia not positive definite: {principal}"
        i1, i2, i3 = principal  # ascending, so i1 + i2 >= i3 is the binding case
        assert i1 + i2 >= i3 * (1 - 1e-12), f"{name}: principal moments break the triangle inequality"

        has_geometry = name == "center" or name.startswith("sphere_")
        assert (link.find("collision") is not None) == has_geometry, name
        assert (link.find("visual") is not None) == has_geometry, name
        for visual in link.findall("visual"):
            mat = visual.find("material")
            assert mat is not None, name
            color = mat.find("color") if mat.find("color") is not None else colors.get(mat.get("name"))
            assert color is not None, f"{name}: material {mat.get('name')!r} has no color"
            rgba = [float(x) for x in color.get("rgba").split()]
            assert len(rgba) == 4 and all(0 <= x <= 1 for x in rgba), name

    expected_mass = {"center": robot.CENTER_MASS, **{n: robot.KNUCKLE_MASS if n.startswith("knuckle")
                                                      else robot.SPHERE_MASS for n in robot.LINK_NAMES}}
    for name, m in expected_mass.items():
        assert float(links[name].find("inertial/mass").get("value")) == pytest.approx(m)
    for k in range(robot.N_SPHERES):
        r = links[f"sphere_{k}"].find("collision/geometry/sphere").get("radius")
        assert float(r) == robot.SPHERE_RADIUS
        roll, hinge = joints[f"roll_{k}"], joints[f"hinge_{k}"]
        assert (roll.find("parent").get("link"), roll.find("child").get("link")) == ("center", f"knuckle_{k}")
        assert (hinge.find("parent").get("link"), hinge.find("child").get("link")) == (f"knuckle_{k}", f"sphere_{k}")
        assert roll.get("type") == hinge.get("type") == "continuous"


# ---------------------------------------------------------------- PyBullet

def test_pybullet_loads_names_masses_geometry(client):
    body = _load(client, pos=(0.4, -0.3, 2.0), rpy=(0.3, -0.2, 0.7))
    assert client.getNumJoints(body) == N_JOINTS
    assert client.getBodyInfo(body)[0].decode() == "center"
    for i in range(N_JOINTS):
        info = client.getJointInfo(body, i)
        assert info[1].decode() == robot.JOINT_NAMES[i]
        assert info[12].decode() == robot.LINK_NAMES[i]
        assert info[2] == pybullet.JOINT_REVOLUTE
    assert [robot.roll_joint(k) for k in range(3)] == [robot.JOINT_NAMES.index(f"roll_{k}") for k in range(3)]
    assert [robot.hinge_joint(k) for k in range(3)] == [robot.JOINT_NAMES.index(f"hinge_{k}") for k in range(3)]
    assert [robot.sphere_link(k) for k in range(3)] == [robot.LINK_NAMES.index(f"sphere_{k}") for k in range(3)]

    assert client.getDynamicsInfo(body, -1)[0] == pytest.approx(robot.CENTER_MASS)
    i_center = robot.solid_sphere_inertia(robot.CENTER_MASS, robot.CENTER_RADIUS)
    assert client.getDynamicsInfo(body, -1)[2] == pytest.approx((i_center,) * 3)
    assert client.getCollisionShapeData(body, -1)[0][3][0] == pytest.approx(robot.CENTER_RADIUS)
    for k in range(robot.N_SPHERES):
        s = robot.sphere_link(k)
        assert client.getDynamicsInfo(body, s)[0] == pytest.approx(robot.SPHERE_MASS)
        assert client.getDynamicsInfo(body, s)[2] == pytest.approx((0.4 * robot.SPHERE_MASS,) * 3)
        assert client.getDynamicsInfo(body, s - 1)[0] == pytest.approx(robot.KNUCKLE_MASS)
        # URDF_USE_INERTIA_FROM_FILE keeps the knuckle's 1e-5 (without it Bullet invents ~7e-9)
        assert client.getDynamicsInfo(body, s - 1)[2] == pytest.approx((1e-5,) * 3)
        (shape,) = client.getCollisionShapeData(body, s)
        assert shape[2] == pybullet.GEOM_SPHERE
        assert shape[3][0] == pytest.approx(robot.SPHERE_RADIUS)
        assert client.getCollisionShapeData(body, s - 1) == ()

    # link-frame poses (getLinkState 4, 5) come back in single precision: ~1e-7
    center = _base_link_frame(client, body)[:3, 3]
    arms = _sphere_centers(client, body) - center
    np.testing.assert_allclose(np.linalg.norm(arms, axis=1), robot.ARM, atol=1e-6)
    for a in range(3):
        for b in range(a + 1, 3):
            cos = arms[a] @ arms[b] / robot.ARM**2
            assert math.degrees(math.acos(cos)) == pytest.approx(120.0, abs=1e-4)
    normal = np.cross(arms[0], arms[1])
    normal /= np.linalg.norm(normal)
    assert abs(normal @ arms[2]) < 1e-6  # one plane, through the center
    # the plane's normal is the center frame's +z, and sphere 0 lies on its +x
    frame = _base_link_frame(client, body)[:3, :3]
    np.testing.assert_allclose(normal, frame[:, 2], atol=1e-6)
    np.testing.assert_allclose(arms / robot.ARM, robot.arm_directions() @ frame.T, atol=1e-6)


# ---------------------------------------------------------------- yourdfpy

def test_yourdfpy_validates_and_agrees_with_pybullet(client):
    model = yourdfpy.URDF.load(str(URDF), build_collision_scene_graph=True, load_meshes=False)
    assert model.validate()
    assert model.base_link == "center"
    assert list(model.actuated_joint_names) == list(robot.JOINT_NAMES)

    body = _load(client, pos=(1.0, 2.0, 3.0), rpy=(0.5, 0.1, -1.2))
    index = {client.getJointInfo(body, i)[1].decode(): i for i in range(N_JOINTS)}
    rng = np.random.default_rng(0)
    configs = [np.zeros(N_JOINTS)] + [rng.uniform(-math.pi, math.pi, N_JOINTS) for _ in range(4)]
    for cfg in configs:  # in yourdfpy's actuated-joint order
        model.update_cfg(cfg)
        for name, q in zip(model.actuated_joint_names, cfg):
            client.resetJointState(body, index[name], float(q))
        base_inv = np.linalg.inv(_base_link_frame(client, body))
        for i, link in enumerate(robot.LINK_NAMES):
            ours = base_inv @ _link_frame(client, body, i)
            theirs = model.get_transform(link, "center")
            np.testing.assert_allclose(ours[:3, 3], theirs[:3, 3], atol=1e-6, err_msg=f"{link} at {cfg}")
            np.testing.assert_allclose(ours[:3, :3], theirs[:3, :3], atol=1e-6, err_msg=f"{link} at {cfg}")


# ---------------------------------------------------------------- MuJoCo

def _pybullet_totals() -> tuple[float, int]:
    c = bullet_client.BulletClient(connection_mode=pybullet.DIRECT)
    try:
        body = _load(c)
        n = c.getNumJoints(body)
        return sum(c.getDynamicsInfo(body, i)[0] for i in range(-1, n)), n
    finally:
        c.disconnect()


def test_mujoco_compiles_unchanged_file():
    mujoco = pytest.importorskip("mujoco")
    total_mass, n_joints = _pybullet_totals()
    model = mujoco.MjModel.from_xml_path(str(URDF))
    assert model.njnt == model.nq == model.nv == n_joints == N_JOINTS
    assert [model.joint(i).name for i in range(model.njnt)] == list(robot.JOINT_NAMES)
    assert all(t == mujoco.mjtJoint.mjJNT_HINGE for t in model.jnt_type)
    # MuJoCo welds a URDF root to the world and fuses the static center into
    # the world body: its mass drops out, the rest matches Bullet exactly.
    names = [model.body(i).name for i in range(model.nbody)]
    assert names == ["world", *robot.LINK_NAMES]
    assert mujoco.mj_getTotalmass(model) == pytest.approx(total_mass - robot.CENTER_MASS)
    sphere_geoms = [g for g in range(model.ngeom) if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_SPHERE]
    radii = sorted(model.geom_size[g, 0] for g in sphere_geoms)
    assert radii == pytest.approx([robot.CENTER_RADIUS] + [robot.SPHERE_RADIUS] * 3)


def test_mujoco_free_joint_root_simulates():
    mujoco = pytest.importorskip("mujoco")
    total_mass, n_joints = _pybullet_totals()
    # Same file, unchanged; the free joint is added in the spec before compiling.
    spec = mujoco.MjSpec.from_file(str(URDF))
    spec.body("center").add_freejoint()
    model = spec.compile()
    assert model.njnt == 1 + n_joints
    assert model.nq == 7 + n_joints and model.nv == 6 + n_joints
    assert mujoco.mj_getTotalmass(model) == pytest.approx(total_mass)

    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    for k in range(robot.N_SPHERES):
        np.testing.assert_allclose(data.body(f"sphere_{k}").xpos, robot.sphere_offsets()[k], atol=1e-8)
    data.qvel[:] = np.random.default_rng(1).normal(0.0, 0.5, model.nv)
    for _ in range(50):
        mujoco.mj_step(model, data)
    assert np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.qvel))
    assert data.qpos[2] < 0  # the root fell under gravity: it is not welded
    # joints keep their spheres on their centers: the arms stay rigid
    arms = np.array([data.body(f"sphere_{k}").xpos for k in range(3)]) - data.body("center").xpos
    np.testing.assert_allclose(np.linalg.norm(arms, axis=1), robot.ARM, atol=1e-6)


# ---------------------------------------------------------------- axes and signs

COMMAND = 0.6  # rad; positive, so the sign of the body's motion is unambiguous


@pytest.mark.parametrize("kind", ["roll", "hinge"])
@pytest.mark.parametrize("k", range(robot.N_SPHERES))
def test_joint_axis_and_sign_with_sphere_held(client, kind, k):
    """Hold sphere k, drive one of its joints to +COMMAND: the rest turns by -COMMAND.

    The other spheres turn about that joint's axis through sphere k's center.
    """
    client.setGravity(0, 0, 0)
    client.setTimeStep(1.0 / 240.0)
    body = _load(client, pos=(0.3, -0.2, 2.0), rpy=(0.3, 0.2, 0.1))
    frame = _base_link_frame(client, body)
    start = _sphere_centers(client, body)
    normal = frame[:3, 2]
    d_k = (start[k] - frame[:3, 3]) / robot.ARM
    axis = normal if kind == "roll" else np.cross(normal, d_k)  # t_k = n x d_k for the hinge

    s = robot.sphere_link(k)
    held = client.getLinkState(body, s, computeForwardKinematics=True)
    cid = client.createConstraint(body, s, -1, -1, pybullet.JOINT_FIXED, [0, 0, 0], [0, 0, 0], held[4],
                                  childFrameOrientation=held[5])
    client.changeConstraint(cid, maxForce=1e5)
    driven = robot.roll_joint(k) if kind == "roll" else robot.hinge_joint(k)
    for j in range(N_JOINTS):  # every other joint holds at 0
        client.setJointMotorControl2(body, j, pybullet.POSITION_CONTROL,
                                     targetPosition=COMMAND if j == driven else 0.0, force=1000)
    for _ in range(500):
        client.stepSimulation()

    assert client.getJointState(body, driven)[0] == pytest.approx(COMMAND, abs=1e-3)
    if kind == "hinge":  # a positive hinge angle swings the body to the -n side of its plane
        assert (_base_link_frame(client, body)[:3, 3] - frame[:3, 3]) @ normal < -0.1
    end = _sphere_centers(client, body)
    assert np.linalg.norm(end[k] - start[k]) < 0.01
    others = [j for j in range(3) if j != k]
    for sign, close in ((-1, True), (+1, False)):
        predicted = start[k] + (start - start[k]) @ rotation(axis, sign * COMMAND).T
        err = np.abs(predicted[others] - end[others]).max()
        assert (err < 1e-3) == close, f"{kind}_{k}: sign {sign:+d} off by {err}"


# ---------------------------------------------------------------- README

def _readme_python_blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)


def test_readme_snippets_run():
    blocks = _readme_python_blocks()
    assert len(blocks) >= 3, "urdf/README.md should show loading in PyBullet, yourdfpy and MuJoCo"
    for block in blocks:
        exec(compile(block, str(README), "exec"), {"__name__": "readme"})  # each asserts what it shows


def test_readme_link_table_matches_code():
    rows = re.findall(r"^\|\s*(\d+)\s*\|\s*`(\w+)`\s*\|\s*`(\w+)`\s*\|", README.read_text(), flags=re.M)
    assert [(int(i), link, joint) for i, link, joint in rows] == [
        (i, robot.LINK_NAMES[i], robot.JOINT_NAMES[i]) for i in range(N_JOINTS)]
    # the dimensions table: each constant's row states its value in code
    table = dict(re.findall(r"^\|[^|\n]*\|\s*`([A-Z_]+)`\s*\|\s*([^|\n]*?)\s*\|", README.read_text(), flags=re.M))
    for name in ("SPHERE_RADIUS", "ARM", "SPHERE_MASS", "CENTER_MASS", "KNUCKLE_MASS", "CENTER_RADIUS"):
        assert name in table, f"urdf/README.md has no row for {name}"
        assert float(table[name]) == getattr(robot, name), f"{name}: README {table[name]}, code {getattr(robot, name)}"
    angles = [float(a) for a in re.findall(r"[0-9.]+", table["SPHERE_ANGLES"].split("degrees")[0])]
    assert np.allclose(np.radians(angles), robot.SPHERE_ANGLES)
    total = re.search(r"^\| total mass \|[^|]*\|\s*([0-9.]+)\s*\|", README.read_text(), flags=re.M)
    assert total and float(total.group(1)) == pytest.approx(
        3 * robot.SPHERE_MASS + robot.CENTER_MASS + 3 * robot.KNUCKLE_MASS)
