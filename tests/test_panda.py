"""The shipped Franka Panda: URDF == the manufacturer's DH table, kinematics == autograd and pytorch-kinematics,
collision spheres and self-collision pairs, the sphere-distance maps, bad input, and the reaching example."""

import fnmatch
import importlib.util
import math
import sys
from importlib.resources import files
from pathlib import Path

import pytest
import tomllib
import torch
from random_fabrics import jacobians

import torchfabrics as tf
from torchfabrics import presets
from torchfabrics.components import BaseInertia, JointLimits, SelfCollisionDistance, SphereDistance, Spheres
from torchfabrics.maps import Context, Function, autograd_jacobians
from torchfabrics.robots import PANDA_READY, load_panda, load_spheres

ROOT = Path(__file__).resolve().parents[1]
# Craig (modified) DH of the Panda, (a_{i-1}, d_i, alpha_{i-1}), then the flange (d = 0.107) and TCP (0.1034)
DH = [(0, 0.333, 0), (0, 0, -math.pi / 2), (0, 0.316, math.pi / 2), (0.0825, 0, math.pi / 2),
      (-0.0825, 0.384, -math.pi / 2), (0, 0, math.pi / 2), (0.088, 0, math.pi / 2)]  # fmt: skip


@pytest.fixture(scope="module")
def panda():
    return load_panda()


def random_q(panda, B, seed=0):
    g = torch.Generator().manual_seed(seed)
    return panda.lower + (panda.upper - panda.lower) * torch.rand(B, panda.n, generator=g, dtype=torch.float64)


def dh_tcp(q):
    """Independent FK from the DH table: T_i = RotX(alpha) TransX(a) RotZ(theta) TransZ(d), one config (7,)."""

    def rot_x(t):
        c, s = math.cos(t), math.sin(t)
        return torch.tensor([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]], dtype=torch.float64)

    def rot_z(t):
        c, s = math.cos(t), math.sin(t)
        return torch.tensor([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]], dtype=torch.float64)

    def trans(x, z):
        T = torch.eye(4, dtype=torch.float64)
        T[0, 3], T[2, 3] = x, z
        return T

    T = torch.eye(4, dtype=torch.float64)
    for (a, d, alpha), theta in zip(DH, q.tolist(), strict=True):
        T = T @ rot_x(alpha) @ trans(a, 0) @ rot_z(theta) @ trans(0, d)
    flange = T @ trans(0, 0.107)
    return flange[:3, 3], (flange @ trans(0, 0.1034))[:3, 3]


def test_urdf_matches_dh_table(panda):
    """The shipped URDF reproduces the manufacturer's DH kinematics (flange and TCP) to float64 rounding."""
    q = random_q(panda, 8)
    tcp = panda.end_effector()(q)
    flange = panda.points(["panda_link8"], [[0.0, 0.0, 0.0]])(q)
    for b in range(8):
        f_ref, t_ref = dh_tcp(q[b])
        torch.testing.assert_close(flange[b], f_ref, rtol=0, atol=1e-12)
        torch.testing.assert_close(tcp[b], t_ref, rtol=0, atol=1e-12)


def test_limits_ready_and_names(panda):
    assert panda.n == 7 and panda.end_link == "panda_hand_tcp"
    assert panda.joint_names == tuple(f"panda_joint{i}" for i in range(1, 8))
    assert torch.equal(panda.ready, torch.tensor(PANDA_READY, dtype=torch.float64))
    assert bool(((panda.ready > panda.lower) & (panda.ready < panda.upper)).all())
    # limits as read by pytorch-kinematics from the same file
    low, high = panda.pk_chain.get_joint_limits()
    assert panda.lower.tolist() == low and panda.upper.tolist() == high


def test_kinematics_equal_autograd_and_pytorch_kinematics(panda):
    q = random_q(panda, 6, seed=1)
    qd = torch.randn(6, 7, dtype=torch.float64, generator=torch.Generator().manual_seed(2))
    spheres = panda.collision_points()
    for ours, ref in zip(jacobians(spheres, q, qd), autograd_jacobians(spheres, q, qd), strict=True):
        torch.testing.assert_close(ours, ref, rtol=0, atol=1e-12)
    # pk rounds the URDF's +-pi/2 origin angles to float32: frames agree to ~1e-7 m (tolerance 1e-6)
    serial = panda.pk_chain.to(dtype=torch.float64)
    x, J, _ = jacobians(panda.end_effector(), q, qd)
    torch.testing.assert_close(x, serial.forward_kinematics(q).get_matrix()[:, :3, 3], rtol=0, atol=1e-6)
    torch.testing.assert_close(J, serial.jacobian(q)[:, :3], rtol=0, atol=1e-6)


def test_shared_motion_equals_separate_calls(panda):
    """Point maps of one chain share its motion through the evaluation context; results equal separate calls."""
    q = random_q(panda, 3, seed=3)
    qd = torch.randn(3, 7, dtype=torch.float64)
    spheres, tcp, ctx = panda.collision_points(), panda.end_effector(), Context(q, qd, {})
    calls = []
    motion = panda.chain.motion
    panda.chain.motion = lambda *state: calls.append(1) or motion(*state)
    try:
        shared = [(lin.x, lin.J.dense(), lin.Jdqd) for lin in (ctx(spheres), ctx(tcp))]
    finally:
        del panda.chain.motion
    assert len(calls) == 1
    for a, b in zip(shared[0] + shared[1], jacobians(spheres, q, qd) + jacobians(tcp, q, qd), strict=True):
        assert torch.equal(a, b)


def test_spheres_cover_the_links(panda):
    """Every point of the straight segments joint origin -> joint origin -> flange -> TCP lies inside a sphere at
    200 random configurations (measured: >= 8.9 mm inside; tests/test_panda_cover.py checks the real links'
    surfaces); 20-60 spheres (32 fitted to the real links, see panda_assets)."""
    S = len(panda.sphere_radii)
    assert 20 <= S <= 60 and bool((panda.sphere_radii > 0).all())
    q = torch.cat([panda.ready[None], random_q(panda, 200, seed=4)])
    nodes = torch.cat(
        [
            panda.chain.frames(q)[:, :, :3, 3],
            panda.points(["panda_link8"], [[0.0, 0.0, 0.0]])(q)[:, None],
            panda.end_effector()(q)[:, None],
        ],
        1,
    )  # (B, 10, 3)
    s = torch.linspace(0, 1, 40, dtype=torch.float64)[:, None]
    samples = (nodes[:, :-1, None] + s * (nodes[:, 1:, None] - nodes[:, :-1, None])).flatten(1, 2)  # (B, 360, 3)
    centers = panda.collision_points()(q).view(q.shape[0], S, 3)
    outside = (torch.cdist(samples, centers) - panda.sphere_radii).min(-1).values  # < 0: inside some sphere
    assert float(outside.max()) < 0


def test_self_collision_pairs(panda):
    """Pairs are on links two or more joints apart and clear at the ready pose; the pair list is not vacuous:
    random configurations within the limits do collide (a few % of them)."""
    pairs, frames = panda.self_collision_pairs, [panda.chain.locate(name)[0] for name in panda.spheres.links]
    assert pairs.shape[0] >= 20
    assert all(abs(frames[i] - frames[j]) >= 2 for i, j in pairs.tolist())
    dist = SelfCollisionDistance(panda.collision_points(), panda.sphere_radii, pairs)
    assert float(dist(panda.ready[None]).min()) > 0.5  # ready: every pair > 1.5 x its summed radii apart
    q = random_q(panda, 2000, seed=5)
    c = panda.collision_points()(q).view(2000, -1, 3)
    gap = (c[:, pairs[:, 0]] - c[:, pairs[:, 1]]).norm(dim=-1) - panda.sphere_radii[pairs].sum(-1)
    assert 0.01 < float((gap.min(-1).values < 0).double().mean()) < 0.5


def test_self_collision_map_equals_autograd(panda):
    """Chain fast path (u^T (J_i - J_j) from the joint twists) == autograd == the generic path (any points map)."""
    q = panda.ready + 0.3 * torch.randn(5, 7, dtype=torch.float64, generator=torch.Generator().manual_seed(6))
    qd = torch.randn(5, 7, dtype=torch.float64, generator=torch.Generator().manual_seed(7))
    spheres, radii, pairs = panda.collision_points(), panda.sphere_radii, panda.self_collision_pairs
    fast = SelfCollisionDistance(spheres, radii, pairs)
    generic = SelfCollisionDistance(Function(spheres.forward), radii, pairs)  # autograd point Jacobians
    x, J, Jdqd = jacobians(fast, q, qd)
    assert J.shape == (5, pairs.shape[0], 7)
    c = spheres(q).view(5, -1, 3)
    direct = (c[:, pairs[:, 0]] - c[:, pairs[:, 1]]).norm(dim=-1) / radii[pairs].sum(-1) - 1
    torch.testing.assert_close(x, direct, rtol=0, atol=1e-14)
    for ours, ref in zip((x, J, Jdqd), autograd_jacobians(fast, q, qd), strict=True):
        torch.testing.assert_close(ours, ref, rtol=0, atol=1e-12)
    for ours, ref in zip((x, J, Jdqd), jacobians(generic, q, qd), strict=True):
        torch.testing.assert_close(ours, ref, rtol=0, atol=1e-12)


def test_sphere_distance_with_point_radii(panda):
    """Link spheres vs obstacles: x = |y - c| / (r_obstacle + r_sphere) - 1; analytic J, Jdot qd == autograd. The base
    link's spheres (frame 0: no joint moves them) get x = 1 and J = 0 against these static spheres."""
    B = 4
    q = panda.ready + 0.2 * torch.randn(B, 7, dtype=torch.float64, generator=torch.Generator().manual_seed(8))
    qd = torch.randn(B, 7, dtype=torch.float64)
    centers = torch.tensor([[0.6, 0.3, 0.3], [0.1, -0.5, 0.5]], dtype=torch.float64).expand(B, 2, 3)
    obstacles = Spheres(centers, torch.full((B, 2), 0.08, dtype=torch.float64))
    dist = SphereDistance(panda.collision_points(), dim=3, radii=panda.sphere_radii)
    x, J, Jdqd = jacobians(dist, q, qd, obstacles=obstacles)
    c = panda.collision_points()(q).view(B, -1, 1, 3)
    direct = (c - obstacles.centers[:, None]).norm(dim=-1) / (0.08 + panda.sphere_radii[:, None]) - 1
    base = panda.collision_points().frames == 0  # (S,)
    assert 0 < int(base.sum()) < len(base)
    direct[:, base] = 1.0
    torch.testing.assert_close(x, direct.flatten(1), rtol=0, atol=1e-14)
    assert not bool(J.view(B, -1, 2, 7)[:, base].any())
    ref = autograd_jacobians(lambda q_: dist(q_, obstacles), q, qd)
    torch.testing.assert_close(J, ref[1], rtol=0, atol=1e-12)
    torch.testing.assert_close(Jdqd, ref[2], rtol=0, atol=1e-12)


def test_shipped_files_are_packaged():
    """The assets (and the notice and license of the pybullet_data meshes the samples and spheres come from) load
    through importlib.resources and match pyproject's package-data globs."""
    assets = files("torchfabrics.robots") / "assets"
    names = sorted(p.name for p in assets.iterdir() if not p.name.startswith((".", "__")))
    assert names == [
        "LICENSE-franka_panda-pybullet_data.txt",
        "NOTICE",
        "panda.urdf",
        "panda_spheres.yaml",
        "panda_surface.npz",
        "ur5_like.urdf",
        "ur5_like_spheres.yaml",
    ]
    globs = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]
    for name in names:
        assert any(fnmatch.fnmatch(name, g) for g in globs["torchfabrics.robots.assets"])


def test_bad_input_raises(panda, tmp_path):
    spheres, radii = panda.collision_points(), panda.sphere_radii
    with pytest.raises(ValueError, match=r"pairs must have shape \(C, 2\)"):
        SelfCollisionDistance(spheres, radii, [0, 5])
    with pytest.raises(ValueError, match="pairs must index two different spheres"):
        SelfCollisionDistance(spheres, radii, [[0, 0]])
    with pytest.raises(ValueError, match="pairs must index two different spheres"):
        SelfCollisionDistance(spheres, radii, [[0, 99]])
    with pytest.raises(ValueError, match="radii must be > 0"):
        SelfCollisionDistance(spheres, -radii, [[0, 5]])
    with pytest.raises(ValueError, match="points must give dim"):
        SelfCollisionDistance(spheres, radii[:5], [[0, 4]])
    with pytest.raises(ValueError, match="unknown link name 'panda_link9'"):
        load_spheres({"spheres": {"panda_link9": [[0, 0, 0, 0.1]]}}, panda.chain)
    with pytest.raises(ValueError, match=r"entries must be finite \[x, y, z, radius > 0\]"):
        load_spheres({"spheres": {"panda_link1": [[0, 0, 0]]}}, panda.chain)
    with pytest.raises(ValueError, match="same or adjacent joint frames"):
        load_spheres(
            {"spheres": {"panda_link7": [[0, 0, 0, 0.1]], "panda_hand": [[0, 0, 0, 0.1]]},
             "self_collision": [["panda_link7", "panda_hand"]]},
            panda.chain,
        )  # fmt: skip
    with pytest.raises(FileNotFoundError, match="spheres: no YAML file"):
        load_spheres(tmp_path / "none.yaml", panda.chain)
    with pytest.raises(ValueError, match="unknown link name 'nope'"):
        panda.points(["nope"], [[0.0, 0.0, 0.0]])
    with pytest.raises(ValueError, match=r"q must have shape \(B, 7\)"):
        panda.end_effector()(torch.zeros(2, 6, dtype=torch.float64))
    dist = SphereDistance(spheres, dim=3, radii=radii)
    q = panda.ready[None]
    with pytest.raises(ValueError, match=r"obstacles.centers must have shape \(1, K, 3\)"):
        dist(q, Spheres(torch.zeros(1, 2, 2).double() + 5, torch.ones(1, 2).double()))
    with pytest.raises(ValueError, match=r"obstacles.radii must have shape \(1, 2\)"):
        Spheres(torch.zeros(1, 2, 3).double(), torch.ones(2).double())
    with pytest.raises(ValueError, match="a point is inside an obstacle"):
        dist(q, Spheres(panda.end_effector()(q)[:, None], torch.full((1, 1), 0.05).double()))
    fabric = tf.Fabric([BaseInertia(), JointLimits(panda.lower, panda.upper)])
    outside = panda.ready.clone()
    outside[3] = 0.1  # joint 4's upper limit is -0.0698
    with pytest.raises(ValueError, match="q is outside the limits"):
        fabric(outside[None], torch.zeros(1, 7, dtype=torch.float64))


def load_example():
    spec = importlib.util.spec_from_file_location("panda_reach", ROOT / "examples" / "panda_reach.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses resolve annotations through sys.modules
    spec.loader.exec_module(module)
    return module


@pytest.mark.slow
def test_panda_reach_example(tmp_path):
    """5 targets among 4 obstacles: each reached to < 2 mm and nearly at rest after 6 s; over the whole
    trajectory (3000 RK4 steps) no joint limit is crossed, no link sphere enters an obstacle and no self-collision
    pair touches — all measured at every step. (The spheres cover the real links, hand and fingers included: at the
    last target, 7 cm above an obstacle, the obstacle barrier slows the last mm: 5.2 mm after the example's 4 s,
    0.75 mm after 6 s; the spheres come within 9 mm of the obstacles.)"""
    example = load_example()
    result = example.reach()
    assert max(result.errors) < 2e-3
    assert max(result.final_speed) < 0.05
    assert result.min_limit_margin > 0
    assert result.min_obstacle_clearance > 0
    assert result.min_self_clearance > 0
    example.plot(result, tmp_path / "panda_reach.png")
    assert (tmp_path / "panda_reach.png").stat().st_size > 10_000


@pytest.mark.slow
def test_panda_reach_obstacles_are_in_the_way():
    """Without the obstacle barrier group the same fabric drives link spheres into the obstacles, so the
    zero-penetration result above is the barrier's doing (measured penetration > 2 cm)."""
    example = load_example()
    robot = load_panda()
    fabric = presets.panda_fabric(robot, obstacles=False)
    obs = torch.tensor(example.OBSTACLES, dtype=torch.float64)
    q, qd, qs = robot.ready[None].clone(), torch.zeros(1, 7, dtype=torch.float64), []
    with torch.no_grad():
        for target in example.TARGETS:
            traj, vel = tf.rollout(fabric, q, qd, example.DT, example.STEPS, goal=torch.tensor([target]).double())
            q, qd = traj[:, -1], vel[:, -1]
            qs.append(traj[0])
    gap, _ = example.clearances(robot, torch.cat(qs), obs)
    assert float(gap.min()) < -0.02
