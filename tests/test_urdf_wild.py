"""URDFs as found in the wild load: encoding declarations (UTF-8 and ISO-8859-1), ``transmission`` / ``gazebo`` /
``ros2_control`` elements, ``package://`` and relative mesh paths, fixed, continuous and floating joints, a mimic
gripper joint (refused on the chain), and every loader error names the file and the element.

The robots (tests/data, see tests/data/NOTICE) are written in the style of ROS descriptions from published
kinematic parameters: a UR5-like arm (DH table) with a parallel gripper, a KUKA iiwa-like arm with STL / OBJ / DAE
collision meshes and a mobile manipulator-like robot."""

import math
import shutil
from pathlib import Path

import pytest
import torch

from torchfabrics.robots import chain_from_urdf, fit_collision_spheres, load_urdf
from torchfabrics.robots.collision import surface_samples

DATA = Path(__file__).parent / "data"
UR5 = DATA / "ur5_like.urdf"
IIWA = DATA / "iiwa_like_description" / "urdf" / "iiwa_like.urdf"
MOBILE = DATA / "mobile_like.urdf"
# the UR5's standard DH table (d, a, alpha) and the iiwa-like arm's joint origins (z, roll)
UR5_DH = [(0.089159, 0, math.pi / 2), (0, -0.425, 0), (0, -0.39225, 0), (0.10915, 0, math.pi / 2),
          (0.09465, 0, -math.pi / 2), (0.0823, 0, 0)]  # fmt: skip
IIWA_OFFSETS = [(0.1575, 0), (0.2025, 1.5708), (0.2045, -1.5708), (0.2155, 1.5708), (0.1845, -1.5708),
                (0.2155, 1.5708), (0.081, -1.5708)]  # fmt: skip


def rot(axis: int, t: float) -> torch.Tensor:
    c, s = math.cos(t), math.sin(t)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    T = torch.eye(4, dtype=torch.float64)
    T[i, i], T[i, j], T[j, i], T[j, j] = c, -s, s, c
    return T


def shift(x=0.0, y=0.0, z=0.0) -> torch.Tensor:
    T = torch.eye(4, dtype=torch.float64)
    T[:3, 3] = torch.tensor([x, y, z], dtype=torch.float64)
    return T


def random_q(robot, B=6, seed=0):
    g = torch.Generator().manual_seed(seed)
    lower = torch.where(torch.isfinite(robot.lower), robot.lower, -math.pi)
    upper = torch.where(torch.isfinite(robot.upper), robot.upper, math.pi)
    return lower + (upper - lower) * torch.rand(B, robot.n, generator=g, dtype=torch.float64)


def test_ur5_like_matches_its_dh_table_and_pytorch_kinematics():
    """The UR5-like arm (xml declaration with encoding, transmissions, ros2_control, gazebo plugins, a world link,
    a continuous wrist): its tool0 frame == the standard DH product Rz(q) Tz(d) Tx(a) Rx(alpha) (the URDF rounds
    pi/2 to 1.570796327: error ~1e-9), the TCP 0.13 m along it, and pytorch-kinematics' FK of the same joints."""
    robot = load_urdf(UR5, end_link="tcp")
    assert robot.name == "ur5_like" and robot.n == 6 and robot.joint_names[0] == "shoulder_pan_joint"
    upper = torch.tensor([2 * math.pi, 2 * math.pi, math.pi, 2 * math.pi, 2 * math.pi], dtype=torch.float64)
    torch.testing.assert_close(robot.upper[:5], upper, rtol=0, atol=1e-11)  # the URDF's 6.28318530718
    assert robot.upper[5] == math.inf and robot.lower[5] == -math.inf  # wrist_3_joint: continuous
    q = random_q(robot)
    frames = robot.chain.link_transforms(q, ["tool0", "tcp"])
    for b in range(len(q)):
        T = torch.eye(4, dtype=torch.float64)
        for (d, a, alpha), theta in zip(UR5_DH, q[b].tolist(), strict=True):
            T = T @ rot(2, theta) @ shift(z=d) @ shift(x=a) @ rot(0, alpha)
        torch.testing.assert_close(frames[b, 0], T, rtol=0, atol=1e-8)
        torch.testing.assert_close(frames[b, 1], T @ shift(z=0.13), rtol=0, atol=1e-8)
    theirs = robot.pk_chain.to(dtype=torch.float64).forward_kinematics(q).get_matrix()
    torch.testing.assert_close(theirs, frames[:, 1], rtol=0, atol=2e-6)  # pk rounds rpy to float32


def test_iiwa_like_matches_its_link_offsets():
    """The iiwa-like arm (meshes by package:// and relative paths): the tool frame == prod Tz(z_i) Rx(roll_i)
    Rz(q_i), then Tz(0.126)."""
    robot = load_urdf(IIWA, end_link="tool")
    assert robot.n == 7 and robot.chain.link_names[:2] == ("world", "link_0")
    torch.testing.assert_close(robot.upper, torch.tensor([2.967, 2.094, 2.967, 2.094, 2.967, 2.094, 3.054]).double())
    q = random_q(robot)
    tool = robot.chain.link_transforms(q, ["tool"])[:, 0]
    for b in range(len(q)):
        T = torch.eye(4, dtype=torch.float64)
        for (z, roll), theta in zip(IIWA_OFFSETS, q[b].tolist(), strict=True):
            T = T @ shift(z=z) @ rot(0, roll) @ rot(2, theta)
        torch.testing.assert_close(tool[b], T @ shift(z=0.126), rtol=0, atol=1e-12)


def test_encodings_from_files_and_strings():
    """An ISO-8859-1 file with a non-ASCII character loads (read as bytes: its declaration is honoured), and URDF
    text as a str keeps loading with its encoding declaration (lxml refuses such a str)."""
    raw = MOBILE.read_bytes()
    assert b"encoding='ISO-8859-1'" in raw and b"\xa9" in raw
    with pytest.raises(UnicodeDecodeError):
        raw.decode("utf-8")
    assert load_urdf(MOBILE, end_link="gripper_link", root_link="base_link").n == 5
    text = UR5.read_text(encoding="utf-8")
    assert text.startswith('<?xml version="1.0" encoding="utf-8"?>')
    assert chain_from_urdf(text, end_link="tcp").n == 6
    latin = raw.decode("latin-1")
    assert chain_from_urdf("\ufeff" + latin, end_link="gripper_link", root_link="base_link").n == 5


def test_root_link_above_a_floating_joint_and_the_default_axis():
    """The mobile robot floats in 'odom': the chain from there is refused naming the floating joint and the file;
    from root_link='base_link' it loads (prismatic torso, continuous shoulder pan), the wheels' continuous joints
    off the chain. A joint without <axis> turns about x (the URDF default), in pytorch-kinematics' chain too."""
    with pytest.raises(ValueError, match=r"mobile_like.urdf: <joint name='odom_joint'>: unsupported type 'floating'"):
        load_urdf(MOBILE, end_link="gripper_link")
    robot = load_urdf(MOBILE, end_link="gripper_link", root_link="base_link")
    assert robot.joint_names == (
        "torso_lift_joint", "shoulder_pan_joint", "shoulder_lift_joint", "elbow_roll_joint", "wrist_flex_joint"
    )  # fmt: skip
    assert robot.lower[:2].tolist() == [0.0, -math.inf] and robot.upper[:2].tolist() == [0.4, math.inf]
    q = torch.zeros(2, 5, dtype=torch.float64)
    q[1, 3] = math.pi / 2  # elbow roll: about the forearm's x axis, which it points along at q = 0
    points = robot.points(["forearm_link", "forearm_link"], [[0.2, 0.0, 0.0], [0.2, 0.1, 0.0]])(q).view(2, 2, 3)
    torch.testing.assert_close(points[1, 0], points[0, 0])
    torch.testing.assert_close(points[1, 1] - points[1, 0], torch.tensor([0.0, 0.0, 0.1], dtype=torch.float64))
    theirs = robot.pk_chain.to(dtype=torch.float64).forward_kinematics(q).get_matrix()
    torch.testing.assert_close(theirs, robot.chain.link_transforms(q, ["gripper_link"])[:, 0], rtol=0, atol=2e-6)
    assert len(robot.geometry["base_link"]) == 1 + 2 * 16  # each wheel at 16 angles of its turn


def test_mimic_joint_off_the_chain_is_swept_and_on_the_chain_refused():
    """The gripper's fingers hang off the chain: placed on the wrist at 4 openings 0..0.025 m, the mimic finger
    at the same openings as the one it mimics (mirrored); a chain through the mimic joint is refused, naming it."""
    robot = load_urdf(UR5, end_link="tcp")
    shapes = robot.geometry["wrist_3_link"]
    fingers = [g for g in shapes if g.kind == "box" and g.size == (0.02, 0.01, 0.05)]
    assert len(shapes) == 1 + 1 + 8 and len(fingers) == 8
    tool0 = robot.chain.locate("tool0")[1].numpy()
    y = sorted(round(float((torch.from_numpy(tool0).inverse().numpy() @ g.origin)[1, 3]), 6) for g in fingers)
    openings = [0.0, 0.025 / 3, 0.05 / 3, 0.025]
    expected = sorted([round(0.01 + d, 6) for d in openings] + [round(-0.01 - d, 6) for d in openings])
    assert y == expected  # box centers at +-(0.005 + 0.005 + opening)
    with pytest.raises(ValueError, match=r"<joint name='right_finger_joint'>: it mimics joint 'left_finger_joint'"):
        load_urdf(UR5, end_link="right_finger")
    assert load_urdf(UR5, end_link="left_finger").n == 7  # the mimicked joint itself is an ordinary joint


def test_package_and_relative_mesh_paths(tmp_path):
    """package:// meshes resolve to the folder named like the package above the URDF (or from package_dirs), a
    relative one against the URDF's folder; the visual meshes it names are absent, which is no error."""
    robot = load_urdf(IIWA, end_link="tool")
    meshes = [g for shapes in robot.geometry.values() for g in shapes if g.kind == "mesh"]
    assert len(meshes) == 9 and all(g.problem is None and g.mesh.is_file() for g in meshes)
    assert {g.mesh.suffix for g in meshes} == {".stl", ".obj", ".dae"}
    assert meshes[0].size == (0.001, 0.001, 0.001)  # link_0's mesh is in millimetres
    package = DATA / "iiwa_like_description"
    explicit = load_urdf(IIWA, end_link="tool", package_dirs={"iiwa_like_description": package})
    again = [g for shapes in explicit.geometry.values() for g in shapes if g.kind == "mesh"]
    assert [g.mesh.resolve() for g in again] == [g.mesh.resolve() for g in meshes]
    with pytest.raises(FileNotFoundError, match=r"package_dirs\['iiwa_like_description'\]: no folder"):
        load_urdf(IIWA, end_link="tool", package_dirs={"iiwa_like_description": tmp_path / "nowhere"})


def test_missing_meshes_are_an_error_only_when_the_geometry_is_used(tmp_path):
    """The URDF alone, away from its meshes, loads (the kinematics need no mesh); sampling its geometry raises,
    naming the file, the link, the mesh and what to pass. A link whose only geometry is a missing visual mesh
    likewise."""
    lone = tmp_path / "iiwa_like.urdf"
    shutil.copy(IIWA, lone)
    robot = load_urdf(lone, end_link="tool")
    assert robot.n == 7
    message = r"iiwa_like.urdf: <link name='link_0'> <collision> #1 <mesh>: mesh 'package://iiwa_like_description/"
    with pytest.raises(ValueError, match=message + r".*package_dirs=\{'iiwa_like_description'"):
        surface_samples(robot, 10)
    text = UR5.read_text()
    start = text.index("<collision>", text.index('<link name="wrist_1_link">'))
    stripped = tmp_path / "ur5_visual_only.urdf"
    stripped.write_text(text[:start] + text[text.index("</collision>", start) + len("</collision>") :])
    robot = load_urdf(stripped, end_link="tcp")
    assert robot.geometry["wrist_1_link"][0].kind == "mesh"
    with pytest.raises(ValueError, match=r"<link name='wrist_1_link'> <visual> #1 <mesh>: mesh 'package://ur_desc"):
        surface_samples(robot, 10)


JOINT = "<joint name='j1' type='revolute'><parent link='a'/><child link='b'/>{}</joint>"
LINKS = "<link name='a'/><link name='b'/>"
LIMIT = "<limit lower='-1' upper='1'/>"


@pytest.mark.parametrize(
    "body, match",
    [
        (LINKS + JOINT.format("<origin xyz='0 0 abc'/>"), r"<joint name='j1'> <origin>: xyz='0 0 abc' is not 3"),
        (LINKS + JOINT.format("<axis xyz='0 1'/>"), r"<joint name='j1'> <axis>: xyz='0 1' is not 3"),
        (LINKS + JOINT.format("<limit lower='1' upper='-1'/>"), r"<joint name='j1'> <limit>: lower 1.0 > upper"),
        (LINKS + JOINT.format("<limit lower='x' upper='1'/>"), r"<joint name='j1'> <limit>: lower='x'"),
        (LINKS + JOINT.format(""), r"<joint name='j1'>: a revolute joint needs a <limit> \(the URDF spec"),
        (LINKS + JOINT.format("<limit lower='1' upper='1'/>"), r"<joint name='j1'> <limit>: lower 1.0 == upper"),
        (LINKS + JOINT.format("<mimic joint='j0' multiplier='two'/>"), r"<joint name='j1'> <mimic>: multiplier"),
        (LINKS + "<joint name='j1' type='ball'/>", r"<joint name='j1'>: type 'ball' is not one of"),
        (LINKS + "<joint name='j1' type='fixed'><parent link='a'/></joint>", r"<joint name='j1'>: no <child link"),
        (LINKS + JOINT.replace("'b'", "'c'").format(""), r"<joint name='j1'>: undeclared child link 'c'"),
        ("<link name='a'/><link name='a'/>", r"two <link name='a'>"),
        ("<link/>", r"<link> #1: no name attribute"),
        (LINKS + "<xacro:macro name='m'/>", r"<xacro:macro>: this is a xacro file"),
        (LINKS + "<joint name='j1'>", r"mismatched tag: line 1"),
    ],
)
def test_loader_errors_name_the_file_and_the_element(tmp_path, body, match):
    path = tmp_path / "bad.urdf"
    path.write_text(f"<robot name='r' xmlns:xacro='http://www.ros.org/wiki/xacro'>{body}</robot>")
    with pytest.raises(ValueError, match=match) as error:
        load_urdf(path)
    assert str(path) in str(error.value)


def test_malformed_geometry_is_an_error_only_when_used(tmp_path):
    """A box without a size and a geometry with two shapes do not stop the kinematics; sampling them raises,
    naming the element."""
    path = tmp_path / "shapes.urdf"
    path.write_text(
        "<robot name='r'><link name='a'><collision><geometry><box/></geometry></collision></link>"
        "<link name='b'><visual><geometry><sphere radius='1'/><box size='1 1 1'/></geometry></visual></link>"
        + JOINT.format("<axis xyz='0 0 1'/>" + LIMIT) + "</robot>"
    )  # fmt: skip
    robot = load_urdf(path)
    with pytest.raises(ValueError, match=r"<link name='a'> <collision> #1 <box>: no size attribute"):
        surface_samples(robot, 10)
    del robot.geometry["a"]
    with pytest.raises(ValueError, match=r"<link name='b'> <visual> #1 <geometry> needs exactly one shape"):
        surface_samples(robot, 10)


def test_a_link_behind_a_floating_joint_off_the_chain(tmp_path):
    """Off the chain a floating joint is no error; only when its link's geometry is sampled, naming the joint."""
    path = tmp_path / "floating.urdf"
    body = LINKS + JOINT.format("<axis xyz='0 0 1'/>" + LIMIT) + "<link name='c'>{}</link>"
    body += "<joint name='jf' type='floating'><parent link='b'/><child link='c'/></joint>"
    path.write_text(f"<robot name='r'>{body.format('')}</robot>")
    assert load_urdf(path, end_link="b").geometry == {}
    sphere = "<visual><geometry><sphere radius='1'/></geometry></visual>"
    path.write_text(f"<robot name='r'>{body.format(sphere)}</robot>")
    robot = load_urdf(path, end_link="b")
    with pytest.raises(ValueError, match=r"<joint name='jf'>: the links behind a floating joint cannot be placed"):
        surface_samples(robot, 10)


TETRA = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n"


@pytest.mark.parametrize(
    "obj, scale, match",
    [
        (TETRA.replace("v 0 0 1", "v nan 0 1"), "1 1 1", r"nan.obj: vertex 3 is not finite \(\[nan, 0.0, 1.0\]"),
        ("v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n", "1 1 1", r"degenerate.obj has no triangle of positive area"),
        (TETRA, "0 0 0", r"flat.obj: scale must be finite and non-zero; got \[0.0, 0.0, 0.0\]"),
        (TETRA, "1 0 1", r"flat.obj: scale must be finite and non-zero"),
    ],
    ids=["nan", "degenerate", "scale-0", "scale-flat"],
)
def test_bad_meshes_raise_naming_the_file_and_element(tmp_path, obj, scale, match):
    name = match.split(".obj")[0].split(":")[0].split()[-1].strip("\\")
    (tmp_path / f"{name}.obj").write_text(obj)
    link = f"<link name='b'><collision><geometry><mesh filename='{name}.obj' scale='{scale}'/></geometry></collision>"
    path = tmp_path / "r.urdf"
    path.write_text("<robot name='r'><link name='a'/>" + link + "</link>" + JOINT.format(LIMIT) + "</robot>")
    robot = load_urdf(path)  # the kinematics load; the geometry raises when used
    with pytest.raises(ValueError, match=match) as error:
        surface_samples(robot, 10)
    assert str(path) in str(error.value) and "<link name='b'> <collision> #1 <mesh>" in str(error.value)


def test_a_200_joint_chain_loads_and_its_kinematics_match_pytorch_kinematics(tmp_path):
    """pytorch-kinematics copies a chain's frames recursively (a bare RecursionError at 200 joints before)."""
    n = 200
    links = "".join(f"<link name='l{i}'/>" for i in range(n + 1))
    joints = "".join(
        f"<joint name='j{i}' type='revolute'><parent link='l{i}'/><child link='l{i + 1}'/><origin xyz='0.01 0 0'/>"
        f"<axis xyz='0 0 1'/>{LIMIT}</joint>"
        for i in range(n)
    )
    path = tmp_path / "deep.urdf"
    path.write_text(f"<robot name='deep'>{links}{joints}</robot>")
    robot = load_urdf(path)
    q = torch.full((2, n), 0.01, dtype=torch.float64)
    want = robot.pk_chain.to(dtype=torch.float64).forward_kinematics(q).get_matrix()[:, :3, 3]
    got = robot.chain.link_transforms(q, ["l200"])[:, 0, :3, 3]
    torch.testing.assert_close(got, want, rtol=0, atol=1e-6)  # pk rounds origins to float32
    assert 1.5 < float(want[0].norm()) < 2.0  # 200 links of 1 cm, slightly curled


def test_off_chain_joints_are_held_at_a_value_or_their_links_left_out():
    """mobile_head_like.urdf: a pan / tilt head with a camera on the torso and two (mimic) fingers hang off the arm's
    chain. Swept, the torso's frame carries the head at 16 x 16 poses (1 torso + 16 pan + 2 x 256 tilt and camera
    shapes); held, at one pose each (4, placed where the held values put them); left out, none of it (1); the
    fingers, not held, sweep as before. A hold on a chain joint, out of limits or of an unknown joint, and an unknown
    link to leave out raise saying what to do."""
    path, chain = DATA / "mobile_head_like.urdf", {"end_link": "gripper_link", "root_link": "base_link"}
    swept = load_urdf(path, **chain).geometry
    held = load_urdf(path, **chain, hold={"head_pan_joint": 0.5, "head_tilt_joint": -0.25}).geometry
    out = load_urdf(path, **chain, leave_out=["head_pan_link"]).geometry
    assert (len(swept["torso_lift_link"]), len(held["torso_lift_link"]), len(out["torso_lift_link"])) == (529, 4, 1)
    assert len(held["wrist_link"]) == len(swept["wrist_link"]) == 1 + 2 * 6  # the fingers at 6 openings each
    pan = [g for g in held["torso_lift_link"] if g.kind == "cylinder"][0].origin  # the head's pan housing
    assert math.isclose(math.atan2(pan[1, 0], pan[0, 0]), 0.5, abs_tol=1e-12)  # turned by the held pan value
    with pytest.raises(ValueError, match=r"hold: 'elbow_roll_joint' is a joint of the chain; choose root_link"):
        load_urdf(path, **chain, hold={"elbow_roll_joint": 0.0})
    with pytest.raises(ValueError, match=r"hold\['head_tilt_joint'\] must be a number within \[-0.76, 1.45\]"):
        load_urdf(path, **chain, hold={"head_tilt_joint": 2.0})
    with pytest.raises(ValueError, match=r"hold: 'neck' is not a movable joint of the URDF; its movable joints: \["):
        load_urdf(path, **chain, hold={"neck": 0.0})
    with pytest.raises(ValueError, match=r"leave_out names links the URDF does not have: \['hed'\]"):
        load_urdf(path, **chain, leave_out=["hed"])


def test_a_fit_warns_first_about_a_link_carrying_a_swept_head():
    """The head swept over its joints puts 529 shapes on the torso's frame: fit_collision_spheres warns before it
    starts sampling, naming the link and the options (hold, leave_out)."""
    path, chain = DATA / "mobile_head_like.urdf", {"end_link": "gripper_link", "root_link": "base_link"}
    swept = load_urdf(path, **chain)
    with pytest.warns(UserWarning, match=r"link 'torso_lift_link' carries 529 shapes .* hold those joints at a value"):
        with pytest.raises(RuntimeError, match="stop after the warning"):
            with pytest.MonkeyPatch.context() as patch:
                patch.setattr("torchfabrics.robots.collision.surface_samples", _stop)
                fit_collision_spheres(swept)


def _stop(*_args, **_kwargs):
    raise RuntimeError("stop after the warning")
