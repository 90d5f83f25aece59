"""torchfabrics/PandaReach-v0: the Panda-specific contract (the generic one runs over every registered id in the
other test_envs_* files): no action violates a limit, an obstacle or a self-collision pair; a held action comes
to rest; greedy fails on the trap scenes and a scripted detour solves them; the env measures exactly the
distances the fabric's barriers keep positive; the sampler's scenes are collision free and the traps block."""

import numpy as np
import pytest
import torch

from torchfabrics.components import SelfCollisionDistance, SphereDistance, Spheres
from torchfabrics.envs import PandaReachEnv, PandaReachTask, PandaReachVectorEnv
from torchfabrics.envs.harness import first_episode_success, stress
from torchfabrics.envs.panda_reach import WALL
from torchfabrics.envs.policies import greedy, lift_detour, mixed, target_action
from torchfabrics.envs.rng import episode_key
from torchfabrics.envs.state import Scene, State, tree_take


def scenes(task: PandaReachTask, count: int, seed: int = 0):
    """Start configurations and scenes of ``count`` episodes (the first episode of seeds seed..seed+count-1)."""
    keys = episode_key(torch.arange(seed, seed + count), torch.zeros(count, dtype=torch.int64))
    return task.sample(task.draws.draw(keys, task.dtype))


def test_no_action_violates_in_target_mode():
    """>= 1e5 env steps of uniform, bang-bang and adversarial actions: no limit, obstacle or self-collision."""
    env = PandaReachVectorEnv(num_envs=1024)
    result = stress(env, mixed(1024, seed=1), 100, seed=3)
    assert result.steps >= 100_000
    assert result.raises == 0  # no substep left the interior (the barrier maps raise there)
    assert result.violations == 0
    # measured, not assumed: every state stayed strictly inside (min_clearance includes the self-collision pairs)
    assert result.min_clearance > 0 and result.min_limit_margin > 0


def test_the_same_harness_violates_in_acceleration_mode():
    env = PandaReachVectorEnv(num_envs=1024, action_mode="acceleration")
    result = stress(env, mixed(1024, seed=1), 25, seed=3)
    assert result.raises == 0  # no fabric is evaluated: violations are measured from the state
    assert result.violations > 0.01 * result.steps  # > 1 % of the steps (measured: ~2 % in 25 steps)
    assert result.min_clearance < 0 or result.min_limit_margin < 0


def test_a_held_action_comes_to_rest():
    """Random fixed targets (traps included) held for 40 s: the fabric converges (Prop. 8.1)."""
    num_envs = 64
    env = PandaReachVectorEnv(num_envs=num_envs, max_episode_steps=10_000)
    env.reset(seed=5)
    action = np.random.default_rng(0).uniform(-1, 1, (num_envs, 3))
    energies, speeds, ended = [], [], np.zeros(num_envs, bool)
    for _ in range(800):
        _, _, terminated, _, info = env.step(action)
        energies.append(info["energy"])
        speeds.append(np.linalg.norm(info["qd"], axis=-1))
        ended |= terminated  # a success ends (and resets) the episode: judge only the others
        assert not (info["collision"] | info["joint_limit_violation"]).any()
    assert (~ended).sum() >= num_envs // 2
    final = speeds[-1][~ended]  # rad/s; the speed control's target is 1.5
    # measured 3e-3 / 3.6e-2: the arms that stretch toward an unreachable target creep along a nearly flat
    # valley of the potential (energy still falling ~1e-3 per 2.5 s); at rest up to that slow tail
    assert np.median(final) < 1e-2
    assert final.max() < 1e-1
    energy = np.stack(energies)[-600:, ~ended]  # He + psi of the fabric, after the start-up transient (10 s)
    # non-increasing up to the integrator's and float32's error: measured 1e-6 of its scale
    rise = np.diff(energy, axis=0) / np.abs(energy).max(0)
    assert rise.max() < 1e-5


def test_greedy_fails_on_traps_and_a_detour_solves_them():
    success, trap = first_episode_success(PandaReachVectorEnv(num_envs=256), greedy, seed=11)
    rate, trap_rate, open_rate = success.mean(), success[trap].mean(), success[~trap].mean()
    print(f"PandaReach greedy: {rate:.3f} (trap {trap_rate:.3f}, open {open_rate:.3f})")
    assert 0.35 < trap.mean() < 0.65  # about half the scenes are traps (trap_fraction = 0.5)
    assert 0.35 < rate < 0.7  # clearly below 100 % (measured 0.56)
    assert trap_rate < 0.25 and open_rate > 0.85  # measured 0.21 and 0.93
    solved, _ = first_episode_success(PandaReachVectorEnv(num_envs=256, trap_fraction=1.0), lift_detour, seed=11)
    print(f"PandaReach scripted detour on traps: {solved.mean():.3f}")
    assert solved.mean() > 0.8  # the traps are solvable by moving the target (measured 0.96)


def test_the_env_measures_what_the_barriers_keep_positive():
    """min_clearance (m) is the smallest x (r_a + r_b) over the fabric's obstacle and self-collision distance
    spaces (x = |y_a - y_b| / (r_a + r_b) - 1): clearance > 0 exactly when the barrier maps accept the state."""
    task = PandaReachTask(trap_fraction=1.0, dtype=torch.float64)
    q, scene = scenes(task, 256)
    q = q + 0.4 * torch.randn(q.shape, generator=torch.Generator().manual_seed(0), dtype=q.dtype)  # not just starts
    radii, pairs = task.robot.sphere_radii, task.robot.self_collision_pairs
    obstacles = SphereDistance(task.body.points_map, dim=3, radii=radii)
    self_collision = SelfCollisionDistance(task.body.points_map, radii, pairs)
    spheres = Spheres(scene.centers, scene.radii, scene.mask)
    clearance = task.clearance(q, scene)
    inside = torch.nonzero(clearance > 0).flatten()
    outside = torch.nonzero(clearance <= 0).flatten()
    assert len(inside) > 20 and len(outside) > 20  # both cases occur
    sub = Spheres(scene.centers[inside], scene.radii[inside], scene.mask[inside])
    x = obstacles(q[inside], obstacles=sub).view(len(inside), -1, scene.radii.shape[1])  # (B, S, K)
    gap = x * (radii[:, None] + sub.radii[:, None])  # (B, S, K), m
    gap = torch.where(sub.mask[:, None], gap, torch.full_like(gap, float("inf"))).flatten(1).amin(-1)
    i, j = pairs.unbind(-1)
    self_gap = (self_collision(q[inside]) * (radii[i] + radii[j])).amin(-1)
    # float64: the same distances by another route, to rounding
    torch.testing.assert_close(torch.minimum(gap, self_gap), clearance[inside], rtol=0, atol=1e-12)
    for k in outside[:20].tolist():  # each state with clearance <= 0 is refused by one of the barrier maps
        state = q[k : k + 1]
        assert refused(obstacles, state, obstacles=spheres_at(spheres, k)) or refused(self_collision, state)


def refused(fn, *args, **kwargs) -> bool:
    """Whether ``fn(*args, **kwargs)`` raises ValueError (the barrier maps refuse states outside the interior)."""
    try:
        fn(*args, **kwargs)
    except ValueError:
        return True
    return False


def spheres_at(spheres: Spheres, k: int) -> Spheres:
    return Spheres(spheres.centers[k : k + 1], spheres.radii[k : k + 1], spheres.mask[k : k + 1])


def test_scenes_are_collision_free_and_the_traps_block():
    """20 000 sampled episodes: every start is inside the limits and >= 1 cm clear; every goal lies in the target
    box; in trap scenes the start TCP and the goal lie on either side of the wall's plane and the straight segment
    between them runs through the wall."""
    task = PandaReachTask()
    q, scene = scenes(task, 20_000)
    assert bool((task.limit_margin(q) > 0).all())
    assert float(task.clearance(q, scene).min()) > 0.01  # measured 0.020 m (trap starts turn from the wall to it)
    assert bool(((scene.goal >= task.workspace_lo) & (scene.goal <= task.workspace_hi)).all())
    trap = scene.mask[:, 0]
    assert 0.45 < trap.double().mean() < 0.55
    ee, goal, wall = task.end_effector(q)[trap], scene.goal[trap], scene.centers[trap, :WALL]
    along = torch.nn.functional.normalize(wall[:, 0, :2], dim=-1)  # (T, 2): the wall plane's horizontal direction
    normal = torch.stack([-along[:, 1], along[:, 0]], -1)
    side_ee, side_goal = (ee[:, :2] * normal).sum(-1), (goal[:, :2] * normal).sum(-1)  # signed distances (m)
    assert bool((side_ee * side_goal < 0).all())
    t = torch.linspace(0, 1, 201)
    segment = ee[:, None] + t[:, None] * (goal - ee)[:, None]  # (T, 201, 3)
    nearest = torch.cdist(segment, wall).amin(1)  # (T, WALL)
    r = task.config.wall_radius
    assert (nearest.amin(-1) < r).double().mean() > 0.99  # through a sphere (measured 99.4 %)
    # the rest through the holes between four spheres, narrower than the smallest link sphere (r = 0.041 m)
    assert bool((nearest.amin(-1) < r + task.robot.sphere_radii.min()).all())


def test_self_collisions_are_measured_and_prevented():
    """The core measures self-collision pairs: a start in self-collision is refused, a step that ends in one is a
    collision (acceleration mode); in target mode targets inside the arm's own links leave it >= 1 cm clear."""
    task = PandaReachTask(dtype=torch.float64)
    q = task.lower + (task.upper - task.lower) * torch.rand(4096, 7, generator=torch.Generator().manual_seed(1))
    _, scene = scenes(task, 4096)
    empty = Scene(scene.goal, (Spheres(scene.centers, scene.radii, torch.zeros_like(scene.mask)),))  # no obstacles
    clearance = task.clearance(q, empty)  # the self-collision pairs only
    folded, clear = q[clearance < 0][:8], q[clearance > 0.05][:8]
    with pytest.raises(ValueError, match="inside an obstacle"):
        task.reset(torch.arange(8), {"q": folded, "centers": torch.zeros(0, 3), "radii": torch.zeros(0)})
    # acceleration mode, a = 0: semi-implicit Euler moves q by dt qd, so qd = (folded - clear) / dt lands on folded
    accel = PandaReachTask(action_mode="acceleration", dtype=torch.float64)
    hold = torch.zeros(8, dtype=torch.int64)
    start = State(clear, (folded - clear) / accel.config.dt, tree_take(empty, torch.arange(8)), hold)
    after, _, _, terminated, info = accel.step(start, torch.zeros(8, 7, dtype=torch.float64))
    torch.testing.assert_close(after.q, folded, rtol=0, atol=1e-12)
    assert bool(info["collision"].all() & terminated.all())
    # target mode: the target is a sphere center on links 0-5, followed for 5 s
    env = PandaReachVectorEnv(num_envs=256)
    env.reset(seed=2)
    lower = sum(link in {f"panda_link{k}" for k in range(6)} for link in env.task.robot.spheres.links)
    which = torch.randint(0, lower, (256,), generator=torch.Generator().manual_seed(0))  # spheres on links 0-5
    i, j = env.task.body.pairs.unbind(-1)
    r, closest = env.task.sphere_radii, float("inf")
    for _ in range(100):
        target = env.task.body_points(env.state.q)[torch.arange(256), which]  # (256, 3)
        _, _, _, _, info = env.step(target_action(env.task, env.state, target).numpy())
        assert not info["collision"].any()
        points = env.task.body_points(env.state.q)
        closest = min(closest, float(((points[:, i] - points[:, j]).norm(dim=-1) - r[i] - r[j]).min()))
    assert 0.01 < closest < 0.05  # pressed against itself (measured 0.042 m: the rest barrier's clearance)


def test_bad_config_raises_naming_the_argument():
    for bad, message in [
        ({"workspace_lo": (1.0, -1.0, 0.0)}, "workspace_lo and workspace_hi"),
        ({"wall_distance": (0.5, 0.4)}, "wall_distance must be a range"),
        ({"start": (0.0,) * 6}, "start must hold 7"),
        ({"barrier_lam": 0.0}, "barrier_lam"),
        ({"rest_barrier": -1.0}, "rest_barrier"),
    ]:
        with pytest.raises(ValueError, match=message):
            PandaReachEnv(**bad)


def test_float32_default_and_reset_options():
    env = PandaReachEnv()
    start = np.array(env.task.config.start)
    options = {"q": start, "goal": [0.5, 0.2, 0.3], "centers": np.zeros((0, 3)), "radii": np.zeros(0)}
    obs, _ = env.reset(seed=0, options=options)
    assert obs.dtype == np.float32 and obs.shape == (63,) and env.task.dtype == torch.float32
    np.testing.assert_allclose(env.state.q[0].numpy(), start, atol=2.5e-7)  # float32 rounding (half an ulp at 2.1)
    np.testing.assert_allclose(env.state.scene.goal[0].numpy(), [0.5, 0.2, 0.3], atol=1e-7)


def test_render_draws_the_scene():
    """The 3-D frame shows the arm: it changes when the arm moves."""
    env = PandaReachEnv(render_mode="rgb_array", trap_fraction=1.0)
    env.reset(seed=3)
    before = env.render()
    for _ in range(10):
        env.step(np.zeros(3))
    after = env.render()
    assert before.shape == (400, 400, 3) and before.dtype == np.uint8
    assert before.std() > 10  # obstacles, goal and arm are drawn
    assert (np.abs(before.astype(int) - after).sum(-1) > 0).mean() > 0.002  # > 0.2 % of the pixels changed
