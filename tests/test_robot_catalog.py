"""The shipped robots by name (``torchfabrics.robots.SHIPPED``): the UR5-like arm's shipped spheres cover its
collision shapes; ``load_robot`` takes a shipped name or a URDF file and refuses arguments a shipped robot brings
itself."""

import math

import pytest

from torchfabrics.robots import UR5_LIKE_READY, load_robot, load_ur5_like
from torchfabrics.robots import collision as fit


def test_the_shipped_ur5_like_spheres_cover_it_and_keep_apart_at_ready():
    """24 spheres: every fresh surface sample of its collision shapes inside them (at ready and random poses); the
    self-collision pairs are apart at ready (the env's fallback start)."""
    robot = load_ur5_like()
    assert robot.n == 6 and robot.end_link == "tcp" and robot.ready.tolist() == list(UR5_LIKE_READY)
    assert len(robot.spheres.links) == 24 and robot.reach == pytest.approx(0.7165, abs=1e-4)
    outside, worst = fit.coverage(robot, robot.spheres, count=2000)
    assert outside == 0 and worst < 0  # measured: the worst sample 1.6 mm inside
    centers = robot.collision_points()(robot.ready[None]).view(-1, 3)
    i, j = robot.self_collision_pairs.unbind(-1)
    gaps = (centers[i] - centers[j]).norm(dim=-1) - robot.sphere_radii[i] - robot.sphere_radii[j]
    assert len(gaps) > 100 and float(gaps.min()) > 0


def test_load_robot_by_name_or_file_and_its_errors(tmp_path):
    assert load_robot("panda").name == "panda" and load_robot("ur5_like").name == "ur5_like"
    turned = load_robot("ur5_like", ready=[0.0, -1.0, 1.0, -1.0, -1.5, math.pi])
    assert float(turned.ready[1]) == -1.0 and len(turned.spheres.links) == 24  # its own spheres, another ready
    with pytest.raises(ValueError, match=r"\['end_link', 'spheres'\] are for a URDF file"):
        load_robot("panda", end_link="panda_hand", spheres="x.yaml")
    with pytest.raises(FileNotFoundError, match="urdf must be one of"):
        load_robot(tmp_path / "missing.urdf")
