"""torchfabrics/Reach-v0: any robot from its URDF (the generic contract runs over every registered id in the other
test_envs_* files). No action violates a limit, an obstacle or a self-collision pair of the shipped UR5-like arm;
its scenes start clear and its traps block the greedy policy; a URDF file makes an env (spheres fitted once per
process); continuous joints observe as wrapped angles; bad robot arguments raise naming the argument."""

import math
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env

from torchfabrics.envs import ReachEnv, ReachTask, ReachVectorEnv
from torchfabrics.envs.harness import first_episode_success, stress
from torchfabrics.envs.policies import greedy, mixed
from torchfabrics.envs.reach import COLUMNS, ReachConfig, chain_extent
from torchfabrics.envs.rng import episode_key

IIWA = Path(__file__).parent / "data" / "iiwa_like_description" / "urdf" / "iiwa_like.urdf"


def scenes(task: ReachTask, count: int, seed: int = 0):
    keys = episode_key(torch.arange(seed, seed + count), torch.zeros(count, dtype=torch.int64))
    return task.sample(task.draws.draw(keys, task.dtype))


@pytest.mark.slow
def test_no_action_violates_in_target_mode_and_does_in_acceleration_mode():
    """>= 1e5 env steps of uniform, bang-bang and adversarial actions: no limit, obstacle or self-collision (measured:
    0 of 102,400, min clearance 0.012 m); the same harness commanding accelerations violates (measured 2.3 %)."""
    result = stress(ReachVectorEnv(num_envs=1024), mixed(1024, seed=1), 100, seed=3)
    assert result.steps >= 100_000 and result.raises == result.violations == 0
    assert result.min_clearance > 0 and result.min_limit_margin > 0
    seen = []  # stress's unseen hook: called with the scene before the step and the q it reached, counted only on
    # collision rows

    def every_row_unseen(scene, q):
        seen.append((scene.goal.shape[0], tuple(q.shape)))
        return torch.ones(q.shape[0], dtype=torch.bool)

    env = ReachVectorEnv(num_envs=1024, action_mode="acceleration")
    raw = stress(env, mixed(1024, seed=1), 25, seed=3, unseen=every_row_unseen)
    assert raw.raises == 0 and raw.violations > 0.01 * raw.steps
    assert 0 < raw.unseen <= raw.violations and seen and set(seen) == {(1024, (1024, 6))}


def test_scenes_start_clear_and_the_traps_block():
    """20 000 episodes: every start is inside the limits and 2 % of the reach clear of the obstacles and of itself;
    every goal and TCP lies in the workspace cube; where a trap wall keeps its middle row whole, the straight segment
    from the start's TCP to the goal runs through it."""
    task = ReachTask()
    q, scene = scenes(task, 20_000)
    assert bool((task.limit_margin(q) > 0).all())
    assert float(task.clearance(q, scene).min()) >= 0.02 * task.reach - 1e-6
    for points in (scene.goal, task.end_effector(q)):
        assert bool(((points >= task.workspace_lo) & (points <= task.workspace_hi)).all())
    middle = scene.mask[:, :COLUMNS].all(-1)  # a trap whose wall kept its middle row
    whole = middle & (scene.radii[:, :COLUMNS] >= task.config.wall_radius * task.reach - 1e-6).all(-1)
    print(f"traps with the middle row: {middle.double().mean():.3f}, whole: {whole.double().mean():.3f}")
    assert 0.3 < middle.double().mean() < 0.6 and whole.double().mean() > 0.2  # measured 0.36, 0.26
    ee, goal = task.end_effector(q)[whole], scene.goal[whole]
    t = torch.linspace(0, 1, 201)[:, None]
    segment = ee[:, None] + t * (goal - ee)[:, None]  # (T, 201, 3)
    gap = torch.cdist(segment, scene.centers[whole, :COLUMNS]).amin(1) - scene.radii[whole, :COLUMNS]  # (T, COLUMNS)
    assert bool((gap.amin(-1) < 0).all())


def test_the_workspace_cube_holds_every_configuration():
    """``chain_extent`` bounds the TCP and the joint origins in random configurations (continuous joints: any)."""
    robot = ReachTask().robot
    extent = chain_extent(robot)
    lower, upper = robot.lower.clamp(min=-10.0), robot.upper.clamp(max=10.0)
    q = lower + (upper - lower) * torch.rand(4096, robot.n, generator=torch.Generator().manual_seed(0))
    points = torch.cat([robot.chain.frames(q)[:, :, :3, 3], robot.end_effector()(q)[:, None]], 1)
    assert float(points.norm(dim=-1).max()) <= extent


def test_greedy_fails_on_traps():
    success, trap = first_episode_success(ReachVectorEnv(num_envs=256), greedy, seed=11)
    rate, trap_rate, open_rate = success.mean(), success[trap].mean(), success[~trap].mean()
    print(f"Reach (UR5-like) greedy: {rate:.3f} (trap {trap_rate:.3f}, open {open_rate:.3f})")
    assert trap_rate < 0.45 and open_rate > 0.85  # measured 0.27 and 0.92


def test_a_urdf_file_makes_an_env_with_spheres_fitted_once():
    """The iiwa-like arm from tests/data (7 dof, STL / OBJ / DAE meshes): its spheres are fitted at the first make
    and reused by the next in the process; gymnasium's env checker passes."""
    pytest.importorskip("trimesh")
    start = time.perf_counter()
    env = gym.make("torchfabrics/Reach-v0", urdf=str(IIWA), end_link="tool")
    fitted = time.perf_counter() - start
    start = time.perf_counter()
    vec = gym.make_vec("torchfabrics/Reach-v0", num_envs=4, urdf=str(IIWA), end_link="tool")
    print(f"iiwa-like: first make {fitted:.1f} s, second {time.perf_counter() - start:.2f} s")
    assert vec.task.robot.spheres is env.unwrapped.task.robot.spheres  # the process's fit, not a new one
    assert env.action_space.shape == (3,) and env.observation_space.shape == (2 * 7 + 9 + 8 * 5,)
    check_env(env.unwrapped, skip_render_check=True)
    vec.reset(seed=0)
    for _ in range(5):
        *_, info = vec.step(np.zeros((4, 3)))
        assert not (info["collision"] | info["joint_limit_violation"]).any()


def test_package_dirs_is_a_mapping_as_load_urdf_takes_or_name_folder_strings():
    """One spelling as in ``load_urdf`` (a mapping), the shell's "NAME=FOLDER" strings too: the same config, and a
    wrong folder is refused when the env is made (the shipped 65-sphere fit: nothing is fitted here)."""
    pytest.importorskip("trimesh")
    folder = IIWA.parent.parent
    robot = {"urdf": str(IIWA), "end_link": "tool", "spheres": str(folder / "spheres_65.yaml")}
    by_map = ReachConfig(**robot, package_dirs={"iiwa_like_description": folder})
    assert by_map == ReachConfig(**robot, package_dirs=(f"iiwa_like_description={folder}",))
    assert by_map.package_dirs == (f"iiwa_like_description={folder}",)
    env = ReachEnv(**robot, package_dirs={"iiwa_like_description": folder})
    assert len(env.task.robot.sphere_radii) == 65
    with pytest.raises(FileNotFoundError, match=r"package_dirs\['iiwa_like_description'\]: no folder"):
        ReachEnv(**robot, package_dirs={"iiwa_like_description": folder / "nowhere"})
    for bad in ({"": folder}, ("nofolder",), "a=b", {"a": 1}):
        with pytest.raises(ValueError, match="package_dirs must map package names to folders"):
            ReachConfig(package_dirs=bad)


def test_a_mobile_manipulator_with_a_head_goes_from_its_urdf_to_an_env():
    """mobile_head_like.urdf as written (a floating base, wheels, a torso, a pan / tilt head, mimic fingers): the arm's
    chain from base_link, the head held for the fit (``hold``, as a mapping or NAME=VALUE strings), spheres fitted at
    the make; gymnasium's checker passes and random actions collide with nothing."""
    path = str(Path(__file__).parent / "data" / "mobile_head_like.urdf")
    robot = {"urdf": path, "end_link": "gripper_link", "root_link": "base_link"}
    config = ReachConfig(**robot, hold={"head_pan_joint": 0.0, "head_tilt_joint": 0.5})
    assert config.hold == ("head_pan_joint=0.0", "head_tilt_joint=0.5")
    assert ReachConfig(**robot, hold=("head_tilt_joint=0.5", "head_pan_joint=0")) == config
    for bad in ({"head_pan_joint": "up"}, ("head_pan_joint",), "head_pan_joint=0"):
        with pytest.raises(ValueError, match="hold must map joint names to values"):
            ReachConfig(**robot, hold=bad)
    with pytest.raises(ValueError, match="leave_out must be a list of link names"):
        ReachConfig(**robot, leave_out="head_pan_link")
    env = ReachEnv(**robot, hold={"head_pan_joint": 0.0, "head_tilt_joint": 0.5})
    assert env.task.robot.n == 5 and "head_tilt_link" not in env.task.robot.spheres.links  # off the chain: its frame
    check_env(env, skip_render_check=True)
    env.reset(seed=0)
    for _ in range(10):
        *_, info = env.step(env.action_space.sample())
        assert not (info["collision"] or info["joint_limit_violation"])


def test_continuous_joints_observe_as_wrapped_angles():
    """The UR5-like's wrist 3 is continuous: q and q + 2 pi observe the same, in [-1, 1]; its fabric has no margin
    for it (10 of the 12 joint-limit margins)."""
    task = ReachTask(dtype=torch.float64)
    assert task.body.continuous.tolist() == [False] * 5 + [True]
    state, obs = task.reset(torch.arange(64))
    turned = state.q.clone()
    turned[:, 5] += 2 * math.pi * torch.arange(-2, 2, dtype=torch.float64).repeat(16)
    torch.testing.assert_close(task.joint_features(turned), task.joint_features(state.q), rtol=0, atol=1e-12)
    assert float(obs.abs().max()) <= 1
    limits = task.fabric.leaves[1]
    assert limits.map(state.q).shape == (64, 10)


def test_bad_robot_arguments_raise_naming_them():
    for bad, error, message in [
        ({"urdf": "no/such.urdf"}, FileNotFoundError, "urdf must be one of"),
        ({"urdf": ""}, ValueError, "urdf must name"),
        ({"end_link": "tcp"}, ValueError, "end_link"),
        ({"package_dirs": ("nofolder",)}, ValueError, "package_dirs"),
        ({"ready": (0.0,) * 5}, ValueError, r"ready must hold 6 values, one per joint .*; got 5: \[0\.0, 0\.0"),
        ({"wall_position": (0.6, 0.5)}, ValueError, "wall_position"),
    ]:
        with pytest.raises(error, match=message):
            ReachEnv(**bad)


def test_an_arm_with_a_large_goal_weight_keeps_the_guarantee_on_its_true_body():
    """Reach-v0 on the straight-up iiwa-like arm (its shipped 65 spheres; ``presets.goal_weight`` 720: the attractor
    weighs hundreds of times more near the goal) under the guarantee harness's uniform, bang-bang and adversarial
    actions: no violation, no raise, and the true body (samples of its link meshes against the exact spheres) never
    touches an obstacle (measured: 6,400 env steps, 0 / 0 / 0)."""
    pytest.importorskip("trimesh")
    from torchfabrics.envs.surfaces import LinkSurfaces
    from torchfabrics.presets import goal_weight

    folder = IIWA.parent.parent
    env = ReachVectorEnv(num_envs=64, urdf=str(IIWA), end_link="tool", spheres=str(folder / "spheres_65.yaml"),
                         package_dirs={"iiwa_like_description": folder})  # fmt: skip
    assert goal_weight(env.task.robot) > 100
    result = stress(env, mixed(64, seed=1), 100, seed=3, surfaces=LinkSurfaces.of(env.task))
    assert result.steps == 6400 and result.violations == 0 and result.raises == 0
    assert result.surface_violations == 0 and result.min_surface_clearance > 0 and result.min_limit_margin > 0
    print(f"clearance {result.min_clearance * 1e3:.1f} mm, true body {result.min_surface_clearance * 1e3:.1f} mm, "
          f"limit margin {result.min_limit_margin:.3f}")
