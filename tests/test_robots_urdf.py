"""URDF chains and their analytic kinematics: LinkPoints x, J, Jdot qd against forward-mode autograd and
against pytorch-kinematics; batched == per-sample; bad input raises naming the argument."""

import math

import pytest
import pytorch_kinematics as pk
import torch
from random_fabrics import jacobians

from torchfabrics.maps import autograd_jacobians
from torchfabrics.robots import chain_from_urdf, load_urdf

# A test chain with every supported joint kind: tilted axes and rpy origins, a prismatic joint, a continuous
# joint, fixed joints before the first, between and after the last movable joint, and a side branch.
MIXED_URDF = """<robot name="mixed">
  <link name="base"/> <link name="mount"/> <link name="a"/> <link name="b"/> <link name="b_fixed"/>
  <link name="c"/> <link name="d"/> <link name="tool"/> <link name="side"/>
  <joint name="mount_joint" type="fixed"><parent link="base"/><child link="mount"/>
    <origin xyz="0.1 -0.2 0.3" rpy="0.3 -0.2 0.5"/></joint>
  <joint name="j1" type="revolute"><parent link="mount"/><child link="a"/>
    <origin xyz="0 0 0.4" rpy="0 0 0.7"/><axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
  <joint name="j2" type="prismatic"><parent link="a"/><child link="b"/>
    <origin xyz="0.2 0.1 0" rpy="1.1 0.2 -0.4"/><axis xyz="1 1 0"/>
    <limit lower="-0.5" upper="0.5" effort="1" velocity="1"/></joint>
  <joint name="b_fix" type="fixed"><parent link="b"/><child link="b_fixed"/>
    <origin xyz="0 0.3 0.1" rpy="-0.6 0.4 0.9"/></joint>
  <joint name="j3" type="continuous"><parent link="b_fixed"/><child link="c"/>
    <origin xyz="0.3 0 0.2" rpy="0.5 0.5 0"/><axis xyz="0.2 -1 0.4"/></joint>
  <joint name="j4" type="revolute"><parent link="c"/><child link="d"/>
    <origin xyz="0 -0.25 0.15" rpy="-1.2 0 0.3"/><axis xyz="1 0 0"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <joint name="tool_joint" type="fixed"><parent link="d"/><child link="tool"/>
    <origin xyz="0.05 0.02 0.2" rpy="0.1 0.2 0.3"/></joint>
  <joint name="side_joint" type="revolute"><parent link="a"/><child link="side"/>
    <origin xyz="0 0.5 0"/><axis xyz="0 1 0"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
</robot>"""


@pytest.fixture(scope="module")
def mixed():
    return chain_from_urdf(MIXED_URDF, end_link="tool")


@pytest.fixture(scope="module")
def mixed_points(mixed):
    links = list(mixed.link_names)  # every link of the chain, base and fixed links included
    offsets = torch.linspace(-0.3, 0.3, 3 * len(links), dtype=torch.float64).reshape(-1, 3)
    return mixed.points(links, offsets)


def random_state(n, B=6, seed=0):
    g = torch.Generator().manual_seed(seed)
    return torch.randn(B, n, generator=g, dtype=torch.float64), torch.randn(B, n, generator=g, dtype=torch.float64)


def test_mixed_chain_structure(mixed):
    # 4 movable joints (revolute, prismatic, continuous, revolute); the side branch is not on the path
    assert mixed.n == 4 and mixed.joint_names == ("j1", "j2", "j3", "j4")
    assert mixed.link_names == ("base", "mount", "a", "b", "b_fixed", "c", "d", "tool")
    assert mixed.lower.tolist() == [-2.0, -0.5, -math.inf, -1.0]
    assert mixed.upper.tolist() == [2.0, 0.5, math.inf, 1.0]


def test_link_points_equal_autograd(mixed_points):
    """Analytic x, J, Jdot qd == nested forward-mode AD of the same FK (float64: agreement to rounding)."""
    q, qd = random_state(4)
    x, J, Jdqd = jacobians(mixed_points, q, qd)
    xa, Ja, Jdqda = autograd_jacobians(mixed_points, q, qd)
    assert J.shape == (6, 24, 4) and Jdqd.shape == (6, 24)
    torch.testing.assert_close(x, xa, rtol=0, atol=1e-13)
    torch.testing.assert_close(J, Ja, rtol=0, atol=1e-13)
    torch.testing.assert_close(Jdqd, Jdqda, rtol=0, atol=1e-12)


def test_jdot_qd_is_second_derivative_along_path(mixed_points):
    """Jdot qd is d^2/dt^2 x(q + t qd) at t = 0: central second difference, error O(h^2) ~ 1e-7 at h = 1e-3."""
    q, qd = random_state(4, seed=3)
    h = 1e-3
    fd = (mixed_points(q + h * qd) - 2 * mixed_points(q) + mixed_points(q - h * qd)) / h**2
    torch.testing.assert_close(jacobians(mixed_points, q, qd)[2], fd, rtol=0, atol=1e-5)


def test_batched_equals_per_sample(mixed_points):
    q, qd = random_state(4, B=5, seed=1)
    x, J, Jdqd = jacobians(mixed_points, q, qd)
    for b in range(5):
        xb, Jb, Jdqdb = jacobians(mixed_points, q[b : b + 1], qd[b : b + 1])
        torch.testing.assert_close(x[b : b + 1], xb, rtol=0, atol=1e-14)
        torch.testing.assert_close(J[b : b + 1], Jb, rtol=0, atol=1e-14)
        torch.testing.assert_close(Jdqd[b : b + 1], Jdqdb, rtol=0, atol=1e-14)


def test_large_batch_path_equals_small(mixed_points):
    """From B = 256 the cross products switch to the component formula (faster there): same numbers."""
    q, qd = random_state(4, B=300, seed=6)
    big = jacobians(mixed_points, q, qd)
    small = [torch.cat(parts) for parts in zip(*(jacobians(mixed_points, q[k : k + 100], qd[k : k + 100])
                                                for k in range(0, 300, 100)), strict=True)]  # fmt: skip
    for a, b in zip(big, small, strict=True):
        torch.testing.assert_close(a, b, rtol=0, atol=1e-13)


def test_frames_equal_pytorch_kinematics(mixed):
    """Every link frame == pytorch-kinematics' FK. pk rounds the URDF's origin angles to float32 when it builds
    its chain, so the frames agree to ~1e-7 rad * (lever arms ~1 m) per joint: tolerance 2e-6."""
    serial = pk.build_serial_chain_from_urdf(MIXED_URDF, "tool").to(dtype=torch.float64)
    assert tuple(serial.get_joint_parameter_names()) == mixed.joint_names
    q, _ = random_state(4, B=4, seed=2)
    theirs = serial.forward_kinematics(q, end_only=False)
    ours = mixed.link_transforms(q)
    for k, name in enumerate(mixed.link_names):
        torch.testing.assert_close(ours[:, k], theirs[name].get_matrix(), rtol=0, atol=2e-6)


def test_jacobian_equals_pytorch_kinematics(mixed):
    """Linear rows of pk's geometric Jacobian at the tool == our end-point Jacobian (tolerance as above)."""
    serial = pk.build_serial_chain_from_urdf(MIXED_URDF, "tool").to(dtype=torch.float64)
    q, qd = random_state(4, B=4, seed=4)
    _, J, _ = jacobians(mixed.points(["tool"], [[0.0, 0.0, 0.0]]), q, qd)
    torch.testing.assert_close(J, serial.jacobian(q)[:, :3], rtol=0, atol=2e-6)


def test_gradients_through_jacobians(mixed):
    """The analytic path is differentiable (for layers / training): gradcheck w.r.t. q and qd in float64."""
    pts = mixed.points(["d", "tool"], [[0.1, 0.2, 0.0], [0.0, 0.0, 0.1]])
    q, qd = random_state(4, B=2, seed=5)

    def outputs(q, qd):
        x, J, Jdqd = jacobians(pts, q, qd)
        return x, J, Jdqd

    assert torch.autograd.gradcheck(outputs, (q.requires_grad_(), qd.requires_grad_()))


def test_float32_follows_input(mixed_points):
    q, qd = random_state(4)
    x32, J32, Jdqd32 = jacobians(mixed_points, q.float(), qd.float())
    assert x32.dtype == J32.dtype == Jdqd32.dtype == torch.float32
    x, J, Jdqd = jacobians(mixed_points, q, qd)
    # float32 rounding through ~4 chained transforms and products: relative error ~1e-6 of values ~1
    torch.testing.assert_close(Jdqd32.double(), Jdqd, rtol=0, atol=1e-4)
    torch.testing.assert_close(J32.double(), J, rtol=0, atol=1e-5)


def test_default_end_link_is_the_unique_leaf():
    text = MIXED_URDF.replace('<link name="side"/>', "").split('<joint name="side_joint"')[0] + "</robot>"
    assert chain_from_urdf(text).link_names[-1] == "tool"
    with pytest.raises(ValueError, match="several leaf links"):
        chain_from_urdf(MIXED_URDF)


@pytest.mark.parametrize(
    "text, match",
    [
        ("not xml at all", "malformed URDF"),
        ("<robot name='r'><link/></robot>", "malformed URDF"),
        ("<robot name='r'></robot>", "no <link>"),
        (
            "<robot name='r'><link name='a'/><joint name='j' type='revolute'><parent link='a'/>"
            "<child link='ghost'/></joint></robot>",
            "undeclared child link 'ghost'",
        ),
        (
            "<robot name='r'><link name='a'/><link name='b'/><joint name='j' type='floating'><parent link='a'/>"
            "<child link='b'/></joint></robot>",
            "unsupported type 'floating'",
        ),
        (
            "<robot name='r'><link name='a'/><link name='b'/><joint name='j' type='fixed'><parent link='a'/>"
            "<child link='b'/></joint></robot>",
            "no movable joint",
        ),
    ],
)
def test_malformed_urdf_raises(text, match):
    with pytest.raises(ValueError, match=match):
        chain_from_urdf(text)


def test_bad_names_and_types_raise(mixed):
    with pytest.raises(ValueError, match="unknown end_link 'nope'.*valid links"):
        chain_from_urdf(MIXED_URDF, end_link="nope")
    with pytest.raises(ValueError, match="unknown root_link 'nope'"):
        chain_from_urdf(MIXED_URDF, end_link="tool", root_link="nope")
    with pytest.raises(ValueError, match="not below root_link 'c'"):
        chain_from_urdf(MIXED_URDF, end_link="b", root_link="c")
    with pytest.raises(ValueError, match="unknown link name 'side'"):  # off the chain's path
        mixed.points(["side"], [[0.0, 0.0, 0.0]])
    with pytest.raises(TypeError, match="urdf text must be a str"):
        chain_from_urdf(b"<robot/>")
    with pytest.raises(TypeError, match="links must be a sequence"):
        mixed.points("tool", [[0.0, 0.0, 0.0]])
    with pytest.raises(ValueError, match=r"offsets must be finite with shape \(2, 3\)"):
        mixed.points(["a", "b"], [[0.0, 0.0, 0.0]])


def test_wrong_state_shapes_raise(mixed_points):
    q, qd = random_state(4)
    with pytest.raises(ValueError, match=r"q must have shape \(B, 4\).*add a batch dimension"):
        mixed_points(q[0])
    with pytest.raises(ValueError, match=r"q must have shape \(B, 4\)"):
        jacobians(mixed_points, q[:, :3], qd[:, :3])
    with pytest.raises(ValueError, match=r"qd must have shape \(6, 4\)"):
        jacobians(mixed_points, q, qd[:2])
    with pytest.raises(TypeError, match="qd must have dtype torch.float64"):
        jacobians(mixed_points, q, qd.float())


def test_load_urdf_file_and_errors(tmp_path):
    path = tmp_path / "mixed.urdf"
    path.write_text(MIXED_URDF)
    robot = load_urdf(path, end_link="tool")
    assert robot.n == 4 and robot.end_link == "tool" and robot.name == "mixed"
    # default ready: mid-limits, 0 for the continuous joint
    assert robot.ready.tolist() == [0.0, 0.0, 0.0, 0.0]
    with pytest.raises(FileNotFoundError, match="path: no URDF file"):
        load_urdf(tmp_path / "missing.urdf")
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='r'><link name='a'>")
    with pytest.raises(ValueError, match="malformed URDF"):
        load_urdf(bad)
    with pytest.raises(ValueError, match=r"ready must lie strictly inside the joint limits: joint 'j2' is 0\.9, its "
                       r"limits \[-0\.5, 0\.5\]"):  # fmt: skip
        load_urdf(path, end_link="tool", ready=[0.0, 0.9, 0.0, 0.0])
    with pytest.raises(ValueError, match=r"ready must hold 4 values, one per joint \(j1, j2, j3, j4\); got 3: "
                       r"\[0\.1, 0\.2, 0\.3\]"):  # fmt: skip
        load_urdf(path, end_link="tool", ready=[0.1, 0.2, 0.3])
    with pytest.raises(TypeError, match="ready must be 4 joint values"):
        load_urdf(path, end_link="tool", ready="zero")
    with pytest.raises(ValueError, match="has no collision spheres"):
        robot.collision_points()
