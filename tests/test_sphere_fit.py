"""Collision spheres fitted to a URDF's own geometry cover it: freshly sampled surface points, moved by the
kinematics to the ready pose and random configurations, lie inside the spheres (>= 99.9 %, none outside by more
than 1 mm; measured: all inside) on the UR5-like arm (primitives and a swept mimic gripper), the iiwa-like arm
(STL / OBJ / DAE meshes), the mobile manipulator-like robot and the shipped Panda (its shipped mesh samples, half
fitted, a quarter for the growth, a quarter held out), with few spheres; the self-collision pairs skip adjacent
links and links that touch at the ready pose; the spheres round-trip through the spheres YAML."""

import math
import sys
import time
from importlib.resources import files
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml

from torchfabrics.robots import (
    chain_from_urdf,
    fit_collision_spheres,
    load_panda,
    load_spheres,
    load_urdf,
    panda_assets,
    spheres,
)
from torchfabrics.robots import collision as fit
from torchfabrics.robots.figure import spheres_figure
from torchfabrics.robots.shapes import Box, Capsule, Mesh, read_mesh, sample_union
from torchfabrics.robots.urdf_spheres import main as fit_cli
from torchfabrics.robots.urdf_xml import Geometry, origin_matrix, read_urdf

DATA = Path(__file__).parent / "data"
UR5 = DATA / "ur5_like.urdf"
IIWA = DATA / "iiwa_like_description" / "urdf" / "iiwa_like.urdf"
TOLERANCE = 0.001  # m: no fresh sample may be farther than this outside every sphere


def fitted(path, margin=fit.MARGIN, **load):
    robot = load_urdf(path, **load)
    start = time.perf_counter()
    collision = fit_collision_spheres(robot, margin=margin)
    return robot, collision, time.perf_counter() - start


@pytest.fixture(scope="module")
def ur5():
    return fitted(UR5, end_link="tcp")


def check_cover(name, robot, collision, seconds, most, count=4000):
    outside, worst = fit.coverage(robot, collision, count=count)
    per_link = {link: len(r) for link, (_, r) in fit.link_spheres(collision)[0].items()}
    print(f"{name}: {len(collision.links)} spheres {per_link}, fit {seconds:.1f} s, {len(collision.pairs)} sphere "
          f"pairs; fresh samples outside: {outside:.3%}, worst {1000 * worst:+.2f} mm")  # fmt: skip
    assert outside <= 1e-3 and worst <= TOLERANCE
    assert len(collision.links) <= most


def test_ur5_like_spheres_cover_its_primitives(ur5):
    """Cylinders, capsules, a sphere and boxes (measured: 24 spheres, all fresh samples inside)."""
    check_cover("ur5_like", *ur5, most=30)


def test_the_fingers_are_covered_between_the_sweep_openings(ur5):
    """The gripper's fingers were sampled at 4 openings; at openings in between (and at the limits) samples of
    both fingers, the mimic one mirrored, lie inside the wrist's spheres."""
    robot, collision, _ = ur5
    joints = read_urdf(UR5).joints
    wrist = [k for k, link in enumerate(collision.links) if link == "wrist_3_link"]
    centers, radii = collision.centers[wrist].numpy(), collision.radii[wrist].numpy()
    points, normals = Box((0.02, 0.01, 0.05)).sample(2000, seed=3)
    to_gripper = robot.chain.locate("tool0")[1].numpy() @ joints["gripper_mount"].origin
    for opening in (0.0, 0.004, 0.0125, 0.021, 0.025):
        for finger in ("left_finger_joint", "right_finger_joint"):
            T = to_gripper @ joints[finger].origin @ origin_matrix((0, opening, 0.0), (0, 0, 0))
            T = T @ origin_matrix((0, 0.005, 0.025), (0, 0, 0))  # the finger box in the finger link
            moved = points @ T[:3, :3].T + T[:3, 3]
            gap = (np.linalg.norm(moved[:, None] - centers, axis=-1) - radii).min(-1)
            assert gap.max() <= TOLERANCE, (opening, finger, gap.max())


def test_iiwa_like_spheres_cover_its_meshes():
    """STL (one in millimetres), OBJ and DAE meshes, with a primitive housing overlapping two of them (measured:
    32 spheres, all fresh samples inside)."""
    pytest.importorskip("trimesh")
    check_cover("iiwa_like", *fitted(IIWA, end_link="tool"), most=40)


@pytest.mark.slow
def test_mobile_like_spheres_cover_its_base_and_arm():
    """A 0.56 m wide base with its wheels at 16 angles and a 0.6 m torso, fitted with a 0.08 m margin (0.03 m
    would take 45 and 40 spheres), and the arm (measured: 23 spheres, all fresh samples inside)."""
    big = {"base_link": 0.08, "torso_lift_link": 0.08}
    check_cover("mobile_like", *fitted(DATA / "mobile_like.urdf", big, end_link="gripper_link",
                                       root_link="base_link"), most=30)  # fmt: skip


def test_panda_refit_from_the_shipped_samples_covers_the_held_out_ones():
    """The shipped samples of the Panda's real collision meshes (panda_surface.npz, 3000 per link): half fitted
    with the shipped margins, a quarter to grow over, a quarter held out, which the spheres contain at random
    configurations (measured: 29 spheres, none outside)."""
    panda = load_panda()
    data = spheres.load_samples(files("torchfabrics.robots") / "assets" / "panda_surface.npz")
    g = torch.Generator().manual_seed(0)
    order = {link: torch.randperm(3000, generator=g) for link in data}
    part = lambda a, b: {link: (p[order[link][a:b]], n[order[link][a:b]]) for link, (p, n) in data.items()}  # noqa: E731
    margins = {link: panda_assets.BASE_MARGIN if link == "panda_link0" else panda_assets.MARGIN for link in data}
    start = time.perf_counter()
    collision = fit.spheres_from_samples(panda.chain, panda.ready, part(0, 1500), part(1500, 2250), margin=margins)
    seconds = time.perf_counter() - start
    held = part(2250, 3000)
    names = [link for link, (points, _) in held.items() for _ in range(len(points))]
    q = panda.lower + (panda.upper - panda.lower) * torch.rand(8, 7, generator=g, dtype=torch.float64)
    q = torch.cat([panda.ready[None], q])
    world = panda.points(names, torch.cat([p for p, _ in held.values()]))(q).view(len(q), -1, 3)
    centers = panda.points(collision.links, collision.centers)(q).view(len(q), -1, 3)
    outside = (torch.cdist(world, centers) - collision.radii).amin(-1)
    print(f"panda (shipped samples): {len(collision.links)} spheres, fit {seconds:.1f} s; held-out samples outside: "
          f"{float((outside > 0).double().mean()):.3%}, worst {1000 * float(outside.max()):+.2f} mm")  # fmt: skip
    assert float((outside > 0).double().mean()) <= 1e-3 and float(outside.max()) <= TOLERANCE
    assert len(collision.links) <= 34


def test_self_collision_pairs_skip_adjacent_links_and_those_touching_at_ready(ur5):
    """Every pair is two or more joint frames apart and more than 0.5 x its summed radii apart at the ready pose;
    the gripper's pairs with the upper arm and the base are among them."""
    robot, collision, _ = ur5
    links, pairs = collision.links, collision.pairs
    frames = torch.tensor([robot.chain.locate(link)[0] for link in links])
    assert bool(((frames[pairs[:, 0]] - frames[pairs[:, 1]]).abs() >= 2).all())
    c = robot.points(links, collision.centers)(robot.ready[None]).view(-1, 3)
    summed = collision.radii[pairs[:, 0]] + collision.radii[pairs[:, 1]]
    assert bool(((c[pairs[:, 0]] - c[pairs[:, 1]]).norm(dim=-1) / summed - 1 > 0.5).all())
    link_pairs = fit.link_spheres(collision)[1]
    assert {("wrist_3_link", "upper_arm_link"), ("wrist_3_link", "base_link")} <= set(link_pairs)


def test_spheres_yaml_round_trip(ur5, tmp_path):
    """``spheres_text`` -> ``load_urdf(spheres=...)``: the same links and pairs, each written sphere containing
    its fitted one; a ``CollisionSpheres`` loads as well, and ``with_spheres`` attaches one."""
    robot, collision, _ = ur5
    path = tmp_path / "ur5_spheres.yaml"
    path.write_text(fit.spheres_text(collision, "fitted\nfor a test"))
    assert path.read_text().startswith("# fitted\n# for a test\nspheres:")
    loaded = load_urdf(UR5, end_link="tcp", spheres=path).spheres
    assert loaded.links == collision.links and torch.equal(loaded.pairs, collision.pairs)
    assert bool(((loaded.centers - collision.centers).norm(dim=-1) + collision.radii <= loaded.radii + 1e-12).all())
    assert load_urdf(UR5, end_link="tcp", spheres=collision).spheres is collision
    assert robot.with_spheres(collision).collision_points()(robot.ready[None]).shape == (1, 3 * len(collision.links))


def test_the_spheres_figure_draws_every_sphere_and_the_link_surfaces(ur5):
    """One surface per sphere per view, the link geometry's samples as dots in each view, the chain as a line; a
    robot without spheres or a q of the wrong length raises naming it."""
    robot, collision, _ = ur5
    fitted = robot.with_spheres(collision)
    fig = spheres_figure(fitted, q=fitted.ready.tolist())
    assert len(fig.axes) == 2 and f"{len(collision.radii)} collision spheres on" in fig.texts[0].get_text()
    for ax in fig.axes:
        surfaces = [c for c in ax.collections if type(c).__name__ == "Poly3DCollection"]
        dots = [c for c in ax.collections if type(c).__name__ == "Path3DCollection"]
        assert len(surfaces) == len(collision.radii) and len(dots) == len(robot.geometry)
        assert len(ax.lines) == 1 and len(ax.lines[0].get_xdata()) == robot.n + 2  # base, joints, TCP
    with pytest.raises(ValueError, match="has no collision spheres"):
        spheres_figure(robot)
    with pytest.raises(ValueError, match=r"q must hold 6 joint values"):
        spheres_figure(fitted, q=[0.0, 1.0])


def test_a_spheres_yaml_is_refused_on_another_chain_than_it_was_fitted_on(ur5, tmp_path):
    """``spheres_text(..., robot)`` records the chain's joints; the YAML then loads on that chain and is refused on
    one from another root whose links include every link it names (the arm's spheres on a longer chain)."""
    robot, collision, _ = ur5
    arm = load_urdf(UR5, end_link="tcp", root_link="shoulder_link")  # without shoulder_pan_joint
    per_link, pairs = fit.link_spheres(collision)
    per_link = {link: value for link, value in per_link.items() if link in arm.chain.links}  # base_link is not
    pairs = [(a, b) for a, b in pairs if a in per_link and b in per_link]
    text = spheres.spheres_yaml(per_link, pairs, "fitted on the arm from the shoulder", joints=arm.joint_names)
    path = tmp_path / "arm.yaml"
    path.write_text(text)
    assert "chain_joints: [shoulder_lift_joint, elbow_joint," in text
    assert set(load_urdf(UR5, end_link="tcp", root_link="shoulder_link", spheres=path).spheres.links) == set(per_link)
    with pytest.raises(ValueError, match=r"spheres: fitted on the chain of joints \['shoulder_lift_joint'.*but this "
                       r"robot's chain has \['shoulder_pan_joint'"):  # fmt: skip
        load_urdf(UR5, end_link="tcp", spheres=path)
    assert "chain_joints: [shoulder_pan_joint," in fit.spheres_text(collision, "", robot)


def test_the_command_line_writes_a_loadable_yaml(tmp_path, capsys):
    out, figure = tmp_path / "spheres.yaml", tmp_path / "spheres.png"
    fit_cli([str(UR5), "--end-link", "tcp", "--samples", "300", "--out", str(out), "--figure", str(figure)])
    printed = capsys.readouterr().out
    assert "spheres (base_link:" in printed and "fresh surface samples outside every sphere" in printed
    assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and f"wrote {figure}" in printed
    robot = load_urdf(UR5, end_link="tcp")
    assert len(load_spheres(yaml.safe_load(out.read_text()), robot.chain).links) > 6


def test_a_robot_without_geometry_raises():
    with pytest.raises(ValueError, match="robot 'panda' has no link geometry"):
        fit_collision_spheres(load_panda())


CUBE = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=np.float64) / 2
CUBE_FACES = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],  # counter-clockwise
                       [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])  # fmt: skip


@pytest.mark.parametrize(
    "shape, area, distance",
    [
        (Box((0.2, 0.1, 0.06)), 2 * (0.02 + 0.012 + 0.006), lambda p: np.abs(np.abs(p) - [0.1, 0.05, 0.03]).min(-1)),
        (Capsule(0.05, 0.3), 2 * math.pi * 0.05 * 0.3 + 4 * math.pi * 0.05**2,
         lambda p: np.abs(np.linalg.norm(p - np.clip(p * [0, 0, 1], -0.15, 0.15), axis=-1) - 0.05)),
        (Capsule(0.05, 0.3, caps=False), 2 * math.pi * 0.05 * 0.3 + 2 * math.pi * 0.05**2,
         lambda p: np.minimum(np.abs(np.linalg.norm(p[:, :2], axis=-1) - 0.05), np.abs(np.abs(p[:, 2]) - 0.15))),
        (Capsule(0.1, 0.0), 4 * math.pi * 0.01, lambda p: np.abs(np.linalg.norm(p, axis=-1) - 0.1)),
        (Mesh(CUBE, CUBE_FACES), 6.0, lambda p: np.abs(np.abs(p) - 0.5).min(-1)),
    ],
)  # fmt: skip
def test_shapes_sample_their_surfaces(shape, area, distance):
    """Samples on the surface, unit normals pointing out (a step along them leaves the shape, one against enters
    it), the area right, and area-uniform (the fraction with z > 0 is a half)."""
    points, normals = shape.sample(4000, seed=1)
    assert math.isclose(shape.area, area, rel_tol=1e-12)
    assert float(distance(points).max()) < 1e-12
    np.testing.assert_allclose(np.linalg.norm(normals, axis=-1), 1.0, atol=1e-12)
    assert not shape.inside(points + 1e-6 * normals).any() and shape.inside(points - 1e-6 * normals).all()
    assert abs(float((points[:, 2] > 0).mean()) - 0.5) < 0.03
    assert float(np.linalg.norm(points, axis=-1).max()) <= shape.reach + 1e-12


def test_union_samples_drop_what_lies_inside_another_shape():
    """Two overlapping boxes, one turned: ``count`` samples, none strictly inside either box."""
    shift = origin_matrix((0.05, 0.0, 0.0), (0.0, 0.0, 0.3))
    boxes = [Geometry("box", (0.1, 0.1, 0.1), np.eye(4), "a"), Geometry("box", (0.1, 0.1, 0.1), shift, "b")]
    points, normals = sample_union(boxes, 3000, seed=2)
    assert points.shape == normals.shape == (3000, 3)
    for g in boxes:
        local = (points - g.origin[:3, 3]) @ g.origin[:3, :3]
        assert not (np.abs(local) < 0.05 - 1e-9).all(-1).any()


def test_grow_to_cover_puts_every_point_in_a_sphere():
    g = torch.Generator().manual_seed(4)
    centers, radii = torch.rand(5, 3, generator=g, dtype=torch.float64), torch.full((5,), 0.2, dtype=torch.float64)
    points = torch.rand(400, 3, generator=g, dtype=torch.float64)
    grown = spheres.grow_to_cover(centers, radii, points)
    slack = spheres.cover_slack(points)  # every point ends inside by the stated slack, however |p - c| is rounded
    assert 0 < slack < 1e-12
    assert bool((grown >= radii).all()) and bool(((torch.cdist(points, centers) <= grown - 0.5 * slack).any(-1)).all())
    inside = points[(torch.cdist(points, centers) <= radii - 2 * slack).any(-1)]  # inside by more than the slack
    assert torch.equal(spheres.grow_to_cover(centers, radii, inside), radii)


def test_obj_meshes_read_without_trimesh(monkeypatch):
    """Without the ``mesh`` extra an OBJ still reads (``spheres.read_obj``); another format says what to install."""
    monkeypatch.setitem(sys.modules, "trimesh", None)
    read_mesh.cache_clear()
    try:
        folder = DATA / "iiwa_like_description" / "meshes" / "collision"
        assert len(read_mesh(folder / "link_3.obj").faces) == 200
        with pytest.raises(ImportError, match=r"<mesh of link_1>: reading link_1.stl needs trimesh.*\[mesh\]"):
            read_mesh(folder / "link_1.stl", where="<mesh of link_1>")
    finally:
        read_mesh.cache_clear()


def test_mesh_inside_by_face_planes_equals_winding_numbers():
    """A convex mesh tells inside by its face planes, the same answer as winding numbers; a ring is not convex."""
    trimesh = pytest.importorskip("trimesh")
    capsule = trimesh.creation.capsule(height=0.2, radius=0.07, count=[10, 10])
    mesh = Mesh(np.asarray(capsule.vertices), np.asarray(capsule.faces))
    points = np.random.default_rng(5).uniform(-0.1, 0.2, (5000, 3))
    by_planes = mesh.inside(points)
    assert mesh.convex and 0.05 < by_planes.mean() < 0.5
    np.testing.assert_array_equal(by_planes, spheres.winding_number(mesh.vertices, mesh.faces, points) > 0.5)
    ring = trimesh.creation.annulus(0.05, 0.1, 0.1)
    assert not Mesh(np.asarray(ring.vertices), np.asarray(ring.faces)).convex


def test_bad_arguments_raise(ur5):
    robot, _, _ = ur5
    with pytest.raises(ValueError, match=r"margin names links that carry no spheres: \['base'\]"):
        fit_collision_spheres(robot, margin={"base": 0.05})
    with pytest.raises(ValueError, match="end_link and package_dirs are for a URDF path"):
        fit_collision_spheres(robot, end_link="tcp")


def test_odd_link_names_round_trip_through_the_yaml():
    """Link names that YAML would read as numbers, booleans or mappings are written quoted."""
    names = ["0", "a: b", "true"]
    joint = "<joint name='j{}' type='revolute'><parent link='{}'/><child link='{}'/><axis xyz='0 0 1'/>"
    joint += "<limit lower='-1' upper='1'/></joint>"
    text = "<robot name='r'>" + "".join(f'<link name="{n}"/>' for n in names)
    text += joint.format(1, *names[:2]) + joint.format(2, *names[1:]) + "</robot>"
    chain = chain_from_urdf(text, end_link="true")
    per_link = {name: (torch.zeros(1, 3), torch.full((1,), 0.1)) for name in names}
    loaded = load_spheres(yaml.safe_load(spheres.spheres_yaml(per_link, [("true", "0")])), chain)
    assert loaded.links == tuple(names) and loaded.pairs.tolist() == [[2, 0]]


def test_the_local_search_is_bounded_on_large_links():
    """Many spheres (a large or flat link): pair and triple moves try each sphere with its NEAR nearest only
    (O(S NEAR^2) groups, not O(S^2) or O(S^3)), and a cover of more than EXCHANGE_LIMIT spheres is kept as it is."""
    g = torch.Generator().manual_seed(0)
    S = 3 * spheres.ALL_PAIRS
    centers = torch.rand(S, 3, generator=g, dtype=torch.float64)
    chosen = list(range(S))
    pairs, triples = spheres._groups(chosen, 2, centers), spheres._groups(chosen, 3, centers)
    assert len(pairs) <= S * spheres.NEAR and len(triples) <= S * math.comb(spheres.NEAR, 2)
    assert all(len(set(p)) == 2 for p in pairs) and all(len(set(t)) == 3 for t in triples)
    few = list(range(spheres.ALL_PAIRS))
    assert len(list(spheres._groups(few, 2, centers))) == math.comb(spheres.ALL_PAIRS, 2)  # exhaustive while few
    many = list(range(spheres.EXCHANGE_LIMIT + 1))
    cover = torch.eye(len(many), dtype=torch.bool)  # sphere i covers sample i only: nothing to exchange, untried
    assert spheres._exchange(cover, many, torch.rand(len(many), 3, generator=g, dtype=torch.float64)) == many
