"""torchfabrics.presets: each recipe builds from its dataclass of constants, the envs' fabrics are the presets
built from their configs, and a bad constant raises naming its field. The reaching fabric serves any robot: the
Panda's preset is it at scale 1, a robot twice the size moves exactly as the Panda in joint space, the orientation
option turns the TCP to a target rotation, and an arm with short lever arms near its ready pose (a straight-up 7-dof
arm, a mobile manipulator's arm) still converges in seconds through its goal weight."""

import re
from importlib.resources import files
from pathlib import Path

import pytest
import torch

import torchfabrics as tf
from torchfabrics.components import RestPotential, Spheres
from torchfabrics.envs import PandaReachTask, PlanarArmTask, PointMassTask, ReachTask
from torchfabrics.envs.config import preset_config
from torchfabrics.presets import (
    SAFE_DT,
    PandaFabric,
    PlanarArmFabric,
    PointMassFabric,
    ReachingFabric,
    gained,
    goal_weight,
    lever_arm,
    panda_fabric,
    planar_arm_fabric,
    point_mass_fabric,
    reaching_fabric,
    size_scale,
)
from torchfabrics.robots import (
    PANDA_READY,
    CollisionSpheres,
    PlanarArm,
    Robot,
    chain_from_urdf,
    load_panda,
    load_ur5_like,
    load_urdf,
)

D = torch.float64


def test_point_mass_preset_is_the_sec_10_3_fabric():
    fabric = point_mass_fabric().double()
    assert fabric.inputs == ("goal", "obstacles")
    assert len(fabric.leaves) == 4 and len(fabric.forcing) == 1 and fabric.speed.speed == 2.0
    assert all(type(leaf.rest) is RestPotential for leaf in fabric.leaves if leaf.barrier)  # the default
    q, qd = torch.tensor([[1.0, 2.0]], dtype=D), torch.tensor([[0.5, -0.5]], dtype=D)
    obstacles = Spheres(torch.zeros(1, 1, 2, dtype=D), torch.full((1, 1), 0.5, dtype=D))
    assert torch.isfinite(fabric(q, qd, goal=torch.zeros(1, 2, dtype=D), obstacles=obstacles)).all()
    # rest barriers on limits and obstacles, no speed control, a per-call gain on the attractor
    variant = point_mass_fabric(PointMassFabric(rest_barrier=0.4, speed=None), gain_input="gain")
    assert len(variant.forcing) == 1 and variant.speed is None and variant.inputs == ("gain", "goal", "obstacles")
    assert all(leaf.rest.a1 == 0.4 and leaf.rest.a2 == 0 for leaf in variant.leaves if leaf.barrier)


def test_gained_scales_the_goals_potentials_by_the_input_gain():
    """``gained``: the attractor's force and potential times g (the rest barriers' not), so g = 1 is the fabric
    itself bit for bit; the same modules; a fabric without a forcing term on the goal raises."""
    fabric = point_mass_fabric(PointMassFabric(rest_barrier=0.4, speed=None)).double()
    scaled = gained(fabric)
    assert scaled.inputs == ("gain", "goal", "obstacles") and scaled.leaves[0] is fabric.leaves[0]
    assert [t.gain_input for t in scaled.forcing] == ["gain"]  # the attractor; the rest potentials are on the leaves
    q, qd = torch.tensor([[1.0, 2.0], [-1.5, 0.5]], dtype=D), torch.tensor([[0.5, -0.5], [0.0, 0.2]], dtype=D)
    inputs = {"goal": torch.zeros(2, 2, dtype=D), "obstacles": Spheres(torch.zeros(2, 1, 2, dtype=D),
                                                                       torch.full((2, 1), 0.5, dtype=D))}  # fmt: skip
    base, info = fabric(q, qd, return_info=True, **inputs)
    one, info_one = scaled(q, qd, return_info=True, gain=torch.ones(2, dtype=D), **inputs)
    assert torch.equal(one, base) and torch.equal(info_one.potential, info.potential)
    _, three = scaled(q, qd, return_info=True, gain=torch.full((2,), 3.0, dtype=D), **inputs)
    ctx = tf.maps.Context(q, qd, inputs)
    rest = sum(leaf.forcing(ctx, True).potential for leaf in fabric.leaves if leaf.barrier)
    torch.testing.assert_close(three.potential - rest, 3 * (info.potential - rest), rtol=1e-14, atol=0)
    with pytest.raises(ValueError, match="no forcing term on the 'goal' input"):
        gained(tf.Fabric([tf.components.BaseInertia()], [], tf.Damping(minimum=1.0, gain=0.0)))


@pytest.mark.parametrize("task_class", [PointMassTask, PlanarArmTask, PandaReachTask, ReachTask])
def test_the_envs_fabrics_are_the_presets(task_class):
    """Same terms, same constants: an env's fabric and its preset built from the env's config agree on a step."""
    task = task_class(dtype=D)
    state, _ = task.reset(torch.arange(4))
    inputs = task.command(state, torch.zeros(4, task.action_dim, dtype=D)).inputs
    preset = {
        PointMassTask: lambda: point_mass_fabric(preset_config(PointMassFabric, task.config)),
        PlanarArmTask: lambda: planar_arm_fabric(task.body.arm, preset_config(PlanarArmFabric, task.config)),
        PandaReachTask: lambda: panda_fabric(task.robot, preset_config(PandaFabric, task.config)),
        ReachTask: lambda: reaching_fabric(task.robot, preset_config(ReachingFabric, task.config)),
    }[task_class]().double()
    qd = torch.full_like(state.q, 0.3)
    torch.testing.assert_close(preset(state.q, qd, **inputs), task.fabric(state.q, qd, **inputs), rtol=0, atol=0)


def test_the_panda_preset_can_leave_out_its_sphere_groups():
    robot = load_panda()
    assert panda_fabric(robot, obstacles=False).inputs == ("goal",)
    assert len(panda_fabric(robot, self_collision=False).leaves) == len(panda_fabric(robot).leaves) - 1


def test_the_panda_preset_is_the_reaching_fabric_at_the_pandas_size():
    """``reaching_fabric``'s defaults are the Panda's: its size scale is exactly 1 and the two fabrics agree bit for
    bit (float64, a batch of states, obstacles)."""
    robot = load_panda()
    assert size_scale(robot) == 1.0 and ReachingFabric().scaled(1.0) == PandaFabric()
    q, qd, inputs = reaching_state(robot, scale=1.0)
    torch.testing.assert_close(
        reaching_fabric(robot).double()(q, qd, **inputs), panda_fabric(robot).double()(q, qd, **inputs), rtol=0, atol=0
    )


def reaching_state(robot: Robot, scale: float):
    """A batch of 8 states near ready, with a goal and two obstacle spheres ``scale`` times the Panda's scene."""
    g = torch.Generator().manual_seed(0)
    q = robot.ready + 0.3 * torch.randn(8, robot.n, generator=g, dtype=D)
    qd = torch.randn(8, robot.n, generator=g, dtype=D)
    centers = scale * torch.tensor([[[0.5, 0.0, 0.2], [0.0, 0.5, 0.9]]], dtype=D)
    obstacles = Spheres(centers, scale * torch.tensor([[0.05, 0.1]], dtype=D))
    return q, qd, {"goal": scale * torch.tensor([[0.4, 0.2, 0.4]], dtype=D), "obstacles": obstacles}


def test_a_robot_twice_the_size_moves_the_same_in_joint_space():
    """The Panda with every length doubled (URDF origins, spheres) in a doubled scene: the default reaching fabric
    gives the same joint accelerations (its lengths, rates and gains scaled by ``size_scale`` = 2), so the Panda's
    safe dt serves it too."""
    panda = load_panda()
    text = (files("torchfabrics.robots") / "assets" / "panda.urdf").read_text()
    doubled = re.sub(
        r'xyz="([^"]+)"', lambda m: 'xyz="' + " ".join(str(2 * float(v)) for v in m[1].split()) + '"', text
    )
    s = panda.spheres
    spheres = CollisionSpheres(s.links, 2 * s.centers, 2 * s.radii, s.pairs)
    big = Robot(chain_from_urdf(doubled, end_link="panda_hand_tcp"), "panda_hand_tcp", PANDA_READY, spheres)
    assert size_scale(big) == 2.0 and big.reach == pytest.approx(2 * panda.reach, rel=1e-12)
    q, qd, inputs = reaching_state(panda, scale=1.0)
    _, _, doubled_inputs = reaching_state(panda, scale=2.0)
    qdd = reaching_fabric(panda).double()(q, qd, **inputs)
    torch.testing.assert_close(reaching_fabric(big).double()(q, qd, **doubled_inputs), qdd, rtol=1e-9, atol=1e-9)


DATA = Path(__file__).parent / "data"
IIWA = DATA / "iiwa_like_description"


def iiwa_like(spheres: bool = True) -> Robot:
    """The 7-dof iiwa-like arm of tests/data (ready: all zeros, straight up: a singular pose) with its shipped 65
    spheres (its meshes need the mesh extra, as in the iiwa-like tests elsewhere)."""
    pytest.importorskip("trimesh")
    options = {"end_link": "tool", "package_dirs": {"iiwa_like_description": IIWA}}
    return load_urdf(IIWA / "urdf" / "iiwa_like.urdf", spheres=IIWA / "spheres_65.yaml" if spheres else None, **options)


def test_the_lever_arm_is_the_weakest_singular_value_of_the_tcp_jacobian_near_ready():
    """``lever_arm`` equals an independent computation (autograd Jacobians of the TCP's forward kinematics at the
    same seeded poses; 1e-10); the doubled Panda has the Panda's (per unit of size); the Panda's and the UR5-like
    arm's goal weight is exactly 1 (their fabrics unchanged), a straight-up arm's is hundreds, and a rotation target
    raises it (the axes' lever arm is shorter than the position's)."""
    panda = load_panda()
    g = torch.Generator().manual_seed(0)
    q = (panda.ready + 0.5 * (2 * torch.rand(256, 7, generator=g, dtype=D) - 1)).clamp(panda.lower, panda.upper)
    J = torch.func.vmap(torch.func.jacrev(lambda x: panda.end_effector()(x[None])[0]))(q)  # (256, 3, 7)
    expected = float(torch.linalg.svdvals(J)[:, -1].quantile(0.05))
    assert lever_arm(panda) == pytest.approx(expected, rel=1e-10, abs=0)
    text = (files("torchfabrics.robots") / "assets" / "panda.urdf").read_text()
    doubled = re.sub(r'xyz="([^"]+)"', lambda m: 'xyz="' + " ".join(str(2 * float(v)) for v in m[1].split()) + '"',
                     text)  # fmt: skip
    big = Robot(chain_from_urdf(doubled, end_link="panda_hand_tcp"), "panda_hand_tcp", PANDA_READY, panda.spheres)
    assert lever_arm(big) == pytest.approx(lever_arm(panda), rel=1e-9)
    assert goal_weight(panda) == 1.0 and goal_weight(load_ur5_like()) == 1.0
    arm = iiwa_like(spheres=False)
    assert lever_arm(arm) < 0.05 * lever_arm(panda) and goal_weight(arm) > 100
    assert goal_weight(panda, 0.1) > 2 and lever_arm(panda, 0.1) < lever_arm(panda)


def reach_errors(robot: Robot, weight: float | None, obstacles: bool = True, seconds: float = 8.0) -> torch.Tensor:
    """The TCP errors (10,) (m) after ``seconds`` from ready to the TCP at ready + U(-0.5, 0.5) rad (0.2 rad inside
    the limits), semi-implicit safe steps of ``SAFE_DT``; ``obstacles``: a ball of r 6 cm x size 10-14 cm x size off
    the middle of each straight path (the first of 32 draws clear of the start and the target by 2 cm)."""
    g = torch.Generator().manual_seed(1)
    n, s = 10, size_scale(robot)
    lower = torch.where(torch.isfinite(robot.lower), robot.lower + 0.2, robot.ready - 3.0)
    upper = torch.where(torch.isfinite(robot.upper), robot.upper - 0.2, robot.ready + 3.0)
    target = (robot.ready + 0.5 * (2 * torch.rand(n, robot.n, generator=g, dtype=D) - 1)).clamp(lower, upper)
    goal, q0 = robot.end_effector()(target), robot.ready[None].repeat(n, 1)
    inputs = {"goal": goal}
    if obstacles:
        middle = (robot.end_effector()(q0) + goal)[:, None] / 2
        off = torch.nn.functional.normalize(torch.randn(n, 32, 3, generator=g, dtype=D), dim=-1)
        centers = middle + off * s * (0.10 + 0.04 * torch.rand(n, 32, 1, generator=g, dtype=D))
        radii = torch.full((n, 32), 0.06 * s, dtype=D)
        bodies = [robot.collision_points()(q).view(n, -1, 3) for q in (q0, target)]
        clear = torch.minimum(*[Spheres(centers, radii).signed_distance(y, robot.sphere_radii).amin(1) for y in bodies])
        first = (clear > 0.02).long().argmax(-1)
        rows = torch.arange(n)
        inputs["obstacles"] = Spheres(
            centers[rows, first, None], radii[rows, first, None], (clear > 0.02)[rows, first, None]
        )
        assert int(inputs["obstacles"].active.sum()) >= 5
    fabric = reaching_fabric(robot, weight=weight, obstacles=obstacles, self_collision=obstacles).double()
    with torch.no_grad():
        qs, _ = tf.rollout(fabric, q0, torch.zeros_like(q0), SAFE_DT, round(seconds / SAFE_DT), method="semi_implicit",
                           **inputs)  # fmt: skip
    return (robot.end_effector()(qs[:, -1]) - goal).norm(dim=-1)


def test_an_arm_with_short_lever_arms_converges_through_its_goal_weight():
    """The straight-up iiwa-like arm (65 spheres, a ball near each path) and the mobile manipulator's 5-dof arm
    (kinematics only): all 10 targets within 1 mm after 8 s with the default goal weight (measured: 0.67 and 0.12 mm
    at most), where the weight sized by reach alone (1) leaves most of them creeping far off (measured: 9 and 7 of
    10 above 1 mm, up to 80 and 6 mm)."""
    mobile = load_urdf(DATA / "mobile_like.urdf", end_link="gripper_link", root_link="base_link")
    for robot, obstacles in ((iiwa_like(), True), (mobile, False)):
        assert float(reach_errors(robot, None, obstacles).max()) <= 1e-3
        assert int((reach_errors(robot, 1.0, obstacles) > 1e-3).sum()) >= 5


def rotation_error(a: torch.Tensor, b: torch.Tensor) -> float:
    """The angle (rad) of the rotation between a (3, 3) and b (3, 3)."""
    return float(torch.arccos(((torch.trace(a.T @ b) - 1) / 2).clamp(-1, 1)))


def test_the_orientation_attractor_turns_the_tcp_to_the_target_rotation():
    """UR5-like, 10 s from ready at ``SAFE_DT``: with ``orientation=True`` the TCP reaches the pose of a target
    configuration (measured: 0.7 mm, 0.009 rad); the position fabric leaves the rotation 1.2 rad off."""
    robot = load_ur5_like()
    target = robot.ready + torch.tensor([0.3, -0.2, 0.3, 0.2, 0.3, 1.0], dtype=D)
    pose = robot.chain.link_transforms(target[None], [robot.end_link])[0, 0]  # (4, 4)
    inputs = {"goal": pose[None, :3, 3], "orientation": pose[None, :3, :3]}
    q0, qd0 = robot.ready[None], torch.zeros(1, robot.n, dtype=D)
    errors = {}
    for orientation in (True, False):
        fabric = reaching_fabric(robot, orientation=orientation, obstacles=False).double()
        given = inputs if orientation else {"goal": inputs["goal"]}
        with torch.no_grad():
            qs, _ = tf.rollout(fabric, q0, qd0, SAFE_DT, 200, **given)
        end = robot.chain.link_transforms(qs[:, -1], [robot.end_link])[0, 0]
        errors[orientation] = (float((end[:3, 3] - pose[:3, 3]).norm()), rotation_error(end[:3, :3], pose[:3, :3]))
    print(f"UR5-like: (position m, rotation rad) with orientation {errors[True]}, without {errors[False]}")
    assert errors[True][0] < 5e-3 and errors[True][1] < 0.02
    assert errors[False][0] < 5e-3 and errors[False][1] > 0.5


def test_reaching_fabric_needs_spheres_or_says_how_to_fit_them():
    robot = load_urdf(files("torchfabrics.robots") / "assets" / "ur5_like.urdf", end_link="tcp")
    with pytest.raises(ValueError, match="fit_collision_spheres"):
        reaching_fabric(robot)
    fabric = reaching_fabric(robot, obstacles=False, self_collision=False)
    assert fabric.inputs == ("goal",)


def test_bad_constants_raise_naming_the_field():
    for build, message in [
        (lambda: PointMassFabric(limit=0.0), "limit"),
        (lambda: PointMassFabric(speed=-1.0), "speed"),
        (lambda: PlanarArmFabric(points_per_link=0), "points_per_link"),
        (lambda: PandaFabric(barrier_lam=float("nan")), "barrier_lam"),
        (lambda: ReachingFabric(orientation_length=0.0), "orientation_length"),
        (lambda: ReachingFabric().scaled(-1.0), "scale"),
        (lambda: ReachingFabric(capacity=0), "capacity"),
        (lambda: ReachingFabric(activation=None, capacity=8), "capacity needs an activation distance"),
        (lambda: ReachingFabric(goal_weight_radius=0.0), "goal_weight_radius"),
        (lambda: reaching_fabric(load_ur5_like(), weight=0.5), r"weight must be >= 1 .* got 0.5"),
        (lambda: reaching_fabric(load_ur5_like(), weight=float("nan")), "weight"),
        (lambda: planar_arm_fabric(PlanarArm((1.0, 1.0))), "ready"),
    ]:
        with pytest.raises(ValueError, match=message):
            build()
