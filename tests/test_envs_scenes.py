"""Scenes on the obstacle protocol (PandaReach-v0 and Reach-v0): a table under the base, a shelf whose compartments
hold the goals, spheres that move across the workspace, a depth camera's point cloud. Each scene resets and steps;
the clearance is the brute-force signed distance of the link spheres to the exact shapes (the base's spheres left
out against static sets, as in the fabric, so the table under the base is no collision); static scenes see no
violation under random, bang-bang and adversarial actions; moving spheres advance by v dt and stay in their box;
the observation's slots hold each kind's features; the compiled step equals the eager one; bad options raise
naming the field."""

import math

import numpy as np
import pytest
import torch

from torchfabrics import tree
from torchfabrics.components import Boxes, Planes, Points, Spheres
from torchfabrics.envs import PandaReachTask, PandaReachVectorEnv, ReachTask, ReachVectorEnv
from torchfabrics.envs.compiled import CompiledStep
from torchfabrics.envs.config import MAX_DT
from torchfabrics.envs.core import SENSED_MARGIN
from torchfabrics.envs.harness import stress
from torchfabrics.envs.policies import bang_bang, mixed, uniform
from torchfabrics.envs.scene import COVER, capture, features, visible
from torchfabrics.envs.state import Scene, State
from torchfabrics.envs.surfaces import LinkSurfaces

SCENES = {  # name -> config
    "table-plane": {"table": "plane"},
    "table-box": {"table": "box"},
    "shelf": {"table": "box", "shelf": True},
    "moving": {"table": "plane", "moving": 3},
    "cloud": {"table": "plane", "shelf": True, "point_cloud": 256},
}
STATIC = ["table-plane", "table-box", "shelf"]


def group(task, name: str) -> int:
    return [g.name for g in task.layout].index(name)


@pytest.mark.parametrize("task_class", [PandaReachTask, ReachTask], ids=["Panda", "Reach"])
@pytest.mark.parametrize("scene", list(SCENES))
def test_each_scene_resets_and_steps(task_class, scene):
    task = task_class(**SCENES[scene])
    state, obs = task.reset(torch.arange(6))
    assert obs.shape == (6, task.obs_dim) and len(task.observation_names()) == task.obs_dim
    assert len(state.scene.obstacles) == len(task.layout)
    for g, s in zip(task.layout, state.scene.obstacles, strict=True):  # fixed slots per kind, padded and masked
        assert isinstance(s, g.kind) and s.count == g.count and s.active.shape == (6, g.count)
        assert (s.velocities is not None) == g.moving
    for _ in range(3):
        state, obs, reward, terminated, info = task.step(state, uniform(task, state))
        assert bool(torch.isfinite(obs).all()) and float(obs.abs().max()) <= 1
        assert info["struck"].dtype == torch.bool and info["struck"].shape == (6,)
    if scene == "shelf":
        boxes = state.scene.obstacles[group(task, "shelf")]
        assert boxes.count == task.config.shelf_levels + 4 and float(boxes.active.double().mean()) > 0.8


def brute_force_gap(p: torch.Tensor, r: float, s) -> torch.Tensor:
    """Signed surface distances (K,) of one sphere (center p (3,), radius r) to every slot of the set ``s`` of batch 1
    (+inf for empty slots), written out shape by shape."""
    out = []
    for k in range(s.count):
        if not bool(s.active[0, k]):
            out.append(math.inf)
        elif isinstance(s, Spheres):
            out.append(float((p - s.centers[0, k]).norm() - s.radii[0, k] - r))
        elif isinstance(s, Points):
            out.append(float((p - s.points[0, k]).norm() - s.sizes[0, k] - r))
        elif isinstance(s, Planes):
            out.append(float(s.normals[0, k] @ p - s.offsets[0, k] - r))
        elif isinstance(s, Boxes):
            local = s.rotations[0, k].T @ (p - s.centers[0, k])
            excess = local.abs() - s.half_extents[0, k]
            out.append(float(excess.clamp_min(0).norm() + excess.max().clamp_max(0) - r))
    return torch.tensor(out, dtype=torch.float64)


@pytest.mark.parametrize("task_class", [PandaReachTask, ReachTask], ids=["Panda", "Reach"])
def test_clearance_is_the_brute_force_distance_to_the_shapes(task_class):
    """float64, scenes with a box table, a shelf, spheres and moving spheres, configurations off the starts: the
    clearance is the smallest of every moving link sphere's signed distance to every shape (the base's spheres
    against the moving spheres only) and of the self-collision pairs' gaps."""
    task = task_class(table="box", shelf=True, moving=3, dtype=torch.float64)
    state, _ = task.reset(torch.arange(12))
    q = state.q + 0.3 * torch.randn(state.q.shape, generator=torch.Generator().manual_seed(0), dtype=torch.float64)
    clearance = task.clearance(q, state.scene)
    radii, fixed = task.sphere_radii, task.body.fixed
    i, j = task.body.pairs.unbind(-1)
    for b in range(12):
        points = task.body_points(q[b : b + 1])[0]  # (S, 3)
        best = math.inf
        for g, s in zip(task.layout, state.scene.obstacles, strict=True):
            row = tree.take(s, torch.tensor([b]))
            for p in range(points.shape[0]):
                if bool(fixed[p]) and not g.moving:
                    continue
                best = min(best, float(brute_force_gap(points[p], float(radii[p]), row).min()))
        pairs = ((points[i] - points[j]).norm(dim=-1) - radii[i] - radii[j]).min()
        assert abs(min(best, float(pairs)) - float(clearance[b])) < 1e-12


@pytest.mark.parametrize("table", ["plane", "box"])
def test_the_table_under_the_base_is_no_collision(table):
    """The Panda stands on the table (top at z = 0): its base spheres reach 5 cm into it, yet the clearance, the
    fabric and the episode count nothing; the UR5-like's default table lies below its shoulder spheres."""
    task = PandaReachTask(table=table)
    state, _ = task.reset(torch.arange(16))
    top = state.scene.obstacles[group(task, "table")]
    base = task.body_points(state.q)[:, task.body.fixed]  # (B, F, 3)
    assert float(top.signed_distance(base, task.sphere_radii[task.body.fixed]).max()) < -0.04  # inside the table
    assert bool((task.clearance(state.q, state.scene) > 0).all())
    for _ in range(20):  # greedy reaching: no collision (the base stays in the table)
        state, _, _, terminated, info = task.step(state, torch.zeros(16, 3))
        assert not bool((info["collision"] | info["struck"]).any())
    reach = ReachTask(table=table)
    assert reach.table_top < 0  # the UR5-like's shoulder spheres reach below its base's origin
    state, _ = reach.reset(torch.arange(16))
    assert bool((reach.clearance(state.q, state.scene) > 0).all())


@pytest.mark.parametrize("scene", STATIC)
def test_static_scenes_never_violate(scene):
    """16 envs x 200 steps (3,200 env steps) of uniform, bang-bang and adversarial actions (targets inside the
    nearest obstacle, beyond the limits, far away), autoreset on: no collision, no limit crossed, no raise; the
    link spheres' clearance stays > 0, and the real links' (their collision meshes' samples, ``LinkSurfaces``) is no
    smaller (longer: 102,400 env steps of the plane and the shelf scenes in the README, 0 violations of either)."""
    env = PandaReachVectorEnv(num_envs=16, **SCENES[scene])
    result = stress(env, mixed(16, seed=1), 200, seed=3, surfaces=LinkSurfaces.of(env.task))
    print(f"PandaReach {scene}: {result}")
    assert result.steps == 3200 and result.raises == 0 and result.violations == 0 and result.struck == 0
    assert result.min_clearance > 0 and result.min_limit_margin > 0
    assert result.surface_violations == 0 and result.min_surface_clearance >= result.min_clearance


@pytest.mark.slow
@pytest.mark.parametrize("scene", STATIC)
def test_static_scenes_on_reach_never_violate(scene):
    """As above on the UR5-like arm, 64 envs x 150 steps, its collision shapes' samples no nearer than its spheres."""
    env = ReachVectorEnv(num_envs=64, **SCENES[scene])
    result = stress(env, mixed(64, seed=1), 150, seed=3, surfaces=LinkSurfaces.of(env.task))
    print(f"Reach {scene}: {result}")
    assert result.raises == 0 and result.violations == 0 and result.struck == 0 and result.min_clearance > 0
    assert result.surface_violations == 0 and result.min_surface_clearance >= result.min_clearance


def test_moving_spheres_advance_by_v_dt_and_stay_in_their_box():
    """Each step moves every moving sphere by v T (T = substeps dt, v its velocity at the step's start); a velocity
    component that would carry it out of the box within the next step turns inward (positions stay continuous);
    static groups are carried over as they are."""
    task = PandaReachTask(moving=4, moving_speed=0.5, substeps=2, dt=0.025)
    state, _ = task.reset(torch.arange(16))
    k, T = group(task, "moving"), task.config.substeps * task.config.dt
    g = task.layout[k]
    lo, hi = torch.tensor(g.lo), torch.tensor(g.hi)
    # slot 0 of env 0: at the box's +x wall (far from the arm), heading out of it: the next step turns it back
    s = state.scene.obstacles[k]
    centers, velocities = s.centers.clone(), s.velocities.clone()
    centers[0, 0], velocities[0, 0] = torch.tensor([hi[0] - 0.01, 0.9, 1.1]), torch.tensor([0.5, 0.0, 0.0])
    sets = list(state.scene.obstacles)
    sets[k] = tree.rebuild(s, centers=centers, velocities=velocities)
    state = State(state.q, state.qd, task.settle(Scene(state.scene.goal, tuple(sets)), state.q), state.hold)
    assert state.scene.obstacles[k].velocities[0, 0].tolist() == [-0.5, 0.0, 0.0]
    for _ in range(12):
        before, spheres = state.scene.obstacles[k], state.scene.obstacles[0]
        state = task.step(state, bang_bang(task, state)).state
        after = state.scene.obstacles[k]
        torch.testing.assert_close(after.centers, before.centers + T * before.velocities, rtol=0, atol=1e-6)
        assert bool(((after.centers >= lo - 1e-6) & (after.centers <= hi + 1e-6)).all())
        assert torch.equal(after.velocities.abs(), before.velocities.abs())  # only directions change
        assert state.scene.obstacles[0] is spheres
    assert float(after.velocities.norm(dim=-1)[after.active].max()) <= 0.5 + 1e-6


def test_the_observation_slots_hold_each_kinds_features():
    """Joints, velocities, TCP, goal, goal - TCP, then per group its kind's features (the velocities of static
    groups left out), each slot in place; the default scene keeps today's 63 values: 8 x (center, radius, active)."""
    task = PandaReachTask(table="plane", shelf=True, moving=2)
    state, obs = task.reset(torch.arange(8))
    mid = 0.5 * (task.workspace_hi + task.workspace_lo)
    half = 0.5 * (task.workspace_hi - task.workspace_lo)
    start = 2 * task.n + 9
    for g, s in zip(task.layout, state.scene.obstacles, strict=True):
        width = g.count * g.width(3)
        torch.testing.assert_close(obs[:, start : start + width], features(s, g, mid, half).clamp(-1, 1))
        names = task.observation_names()[start : start + width]
        assert names[0] == f"{g.name}[0].{g.feature_names(3)[0]}" and names[-1] == f"{g.name}[{g.count - 1}].active"
        start += width
    assert start == task.obs_dim
    assert task.observation_names()[-4:] == [
        "moving[1].velocity_x",
        "moving[1].velocity_y",
        "moving[1].velocity_z",
        "moving[1].active",
    ]
    assert "table[0].velocity_x" not in task.observation_names()  # static groups: no velocity columns
    default = PandaReachTask()
    state, obs = default.reset(torch.arange(8))
    s = state.scene.spheres
    radius = (s.radii / default.body.max_radius)[..., None]
    today = torch.cat([(s.centers - mid) / half, radius, torch.ones_like(radius)], -1) * s.active[..., None]
    assert obs.shape == (8, 63)
    torch.testing.assert_close(obs[:, 23:], today.flatten(1).clamp(-1, 1), rtol=0, atol=0)


def test_the_cloud_lies_on_the_surfaces_and_replaces_them_for_the_fabric():
    """A depth camera's points: each active point on the surface of a true shape (|signed distance| < 1 mm) but the
    table's (given exactly: the robot's work cell), none in the base's spheres; the fabric and the observation get
    the table and the cloud, the clearance the true shapes."""
    task = PandaReachTask(table="plane", shelf=True, point_cloud=256)
    state, obs = task.reset(torch.arange(4))
    cloud = state.scene.obstacles[group(task, "cloud")]
    table = state.scene.obstacles[group(task, "table")]
    assert cloud.count == 256 and float(cloud.active.double().mean()) > 0.1  # the rest miss, leave the box or are table
    true = task.sets(state.scene, "measured")
    assert not any(isinstance(s, Points) for s in true)
    d = torch.cat([s.signed_distance(cloud.points) for s in true], -1).amin(-1)  # (B, N)
    assert float(d[cloud.active].abs().max()) < 1e-3
    assert float(table.signed_distance(cloud.points)[cloud.active].min()) > 1e-3  # no point of the table
    inputs = task.command(state, torch.zeros(4, 3)).inputs["obstacles"]
    assert [type(s) for s in inputs] == [Planes, Points]
    assert task.obs_dim == 2 * 7 + 9 + 5 + 256 * 5


@pytest.mark.parametrize("count", [64, 400], ids=["sparse", "dense"])
def test_the_inflated_cloud_keeps_a_sphere_off_the_seen_surface_between_its_points(count):
    """A table top (z >= 0 free) seen from above: a sphere of the body radius with its center above the table by
    less than that radius (inside the seen part, sampled densely) reaches into some inflated point, however sparse the
    rays (64: spacing above the radius, 400: below); the same points inflated by the old rule (at most the radius, a
    sphere resting on them sinking between) let it through somewhere where sparse."""
    D, rho = torch.float64, 0.05
    table = Planes(torch.tensor([[[0.0, 0.0, 1.0]]], dtype=D), torch.zeros(1, 1, dtype=D))
    camera, target = torch.tensor([0.0, 0.0, 1.0], dtype=D), torch.zeros(3, dtype=D)
    cloud = capture([table], camera, target, count, 0.6, 3.0, body_radius=rho)
    assert bool(cloud.active.all()) and float(cloud.points[..., 2].abs().max()) < 1e-3
    g = torch.Generator().manual_seed(0)
    xy = (torch.rand(20000, 2, generator=g, dtype=D) - 0.5) * 2 * 0.5 * math.tan(0.6)  # well inside the cone
    centers = torch.cat([xy, rho * torch.rand(20000, 1, generator=g, dtype=D)], -1)
    reach = torch.cdist(centers, cloud.points[0]) - cloud.radii[0]  # (C, N): center to each inflated ball
    assert float(reach.amin(-1).max()) < rho  # every such sphere touches a ball: the fabric keeps it off
    half = ((cloud.radii[0] + rho) ** 2 - rho**2) / (2 * COVER**2)  # (h / sqrt 2 / COVER)^2: the old rule's
    old = rho - torch.sqrt((rho**2 - half).clamp_min(0.0))
    if count == 64:
        assert float((torch.cdist(centers, cloud.points[0]) - old).amin(-1).max()) > rho


def test_visible_sees_the_cone_and_not_behind_a_surface():
    """``visible``: a table top under a box, from above: points of the table in the cone and not under the box are
    seen; those under the box (behind its top) and those outside the cone are not; the box's top is seen; a NaN point
    (a sphere no static shape counts, in ``unseen_contacts``) is not, nor does it blind the others."""
    D = torch.float64
    table = Planes(torch.tensor([[[0.0, 0.0, 1.0]]], dtype=D), torch.zeros(1, 1, dtype=D))
    box = Boxes(torch.tensor([[[0.0, 0.0, 0.3]]], dtype=D), torch.tensor([[[0.1, 0.1, 0.05]]], dtype=D))
    camera, target = torch.tensor([0.0, 0.0, 1.0], dtype=D), torch.zeros(3, dtype=D)
    nan = float("nan")
    points = torch.tensor([[[0.3, 0.0, 0.0], [0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [0.05, 0.0, 0.35], [nan, 0.0, 0.0]]],
                          dtype=D)
    seen = visible([table, box], camera, target, 0.6, points)
    assert seen.tolist() == [[True, False, False, True, False]]  # a non-finite point is seen by no camera


def test_unseen_contacts_tells_the_surfaces_the_camera_sees_from_those_it_does_not():
    """``unseen_contacts``: no contact at a reset start; the table raised over the shoulder's spheres (the shelf
    taken away) is a contact on a surface the default camera sees (its top, in the cone: not unseen), and the same
    contact for a camera looking away from the robot is unseen."""
    task = ReachTask(table="plane", shelf=True, point_cloud=1024)
    away = ReachTask(table="plane", shelf=True, point_cloud=1024, camera_target=(-1.5, 0.0, 1.3))
    state, _ = task.reset(torch.arange(4))
    assert not bool(task.unseen_contacts(state.scene, state.q).any())
    shoulder = task.body_points(state.q)[:, ~task.body.fixed, 2].amin(-1)  # (B,) the lowest moving sphere center
    sets = list(state.scene.obstacles)
    t, k = group(task, "table"), group(task, "shelf")
    sets[t] = tree.rebuild(sets[t], offsets=(shoulder + 0.02)[:, None])  # z >= above the shoulder: it is inside
    sets[k] = tree.rebuild(sets[k], mask=torch.zeros_like(sets[k].active))
    raised = Scene(state.scene.goal, tuple(sets))
    assert bool((task.clearance(state.q, raised) < 0).all())
    assert not bool(task.unseen_contacts(raised, state.q).any())
    assert bool(away.unseen_contacts(raised, state.q).all())
    both = ReachTask(table="plane", shelf=True, point_cloud=1024, camera=((-0.5, 0.0, 1.3), (-0.5, 0.5, 1.3)),
                     camera_target=(-1.5, 0.0, 1.3))  # both look away
    assert bool(both.unseen_contacts(raised, state.q).all())
    helped = ReachTask(table="plane", shelf=True, point_cloud=1024, camera=((-1.5, 0.0, 2.3), (-0.5, 0.0, 1.3)),
                       camera_target=(0.5, 0.0, 0.3))  # the second is the default one: what it sees is seen
    assert not bool(helped.unseen_contacts(raised, state.q).any())


def test_cameras_around_the_robot_see_what_one_camera_does_not():
    """Four cameras around the UR5-like arm (1,024 rays each; the cloud's slots and observations grow fourfold): the
    harness that enters the single camera's unseen surfaces on the table-and-shelf scene (a test above) enters
    nothing: no violation of the exact shapes, by the spheres or by the arm's own collision shapes."""
    around = ((-1.0, 0.0, 1.3), (1.0, 0.0, 1.3), (0.0, -1.0, 1.3), (0.0, 1.0, 1.3))
    one = ReachTask(table="box", shelf=True, point_cloud=1024)
    env = ReachVectorEnv(num_envs=32, table="box", shelf=True, point_cloud=1024, camera=around,
                         camera_target=(0.0, 0.0, 0.3))
    assert env.observation_space.shape[-1] - one.obs_dim == 3 * 1024 * 5
    assert env.task.layout[group(env.task, "cloud")].count == 4 * 1024
    r = stress(env, mixed(32, seed=1), 40, seed=3, unseen=env.task.unseen_contacts, surfaces=LinkSurfaces.of(env.task))
    assert r.raises == r.violations == r.surface_violations == 0 and r.min_clearance > 0


@pytest.mark.parametrize("options", [{}, {"dt": MAX_DT, "method": "euler"}], ids=["default", "dt-max-euler"])
def test_a_cloud_scene_is_violated_only_where_the_camera_does_not_see(options):
    """The guarantee harness (random, bang-bang and adversarial actions) on the UR5-like arm's point-cloud scene of
    a table and a shelf, measured on the true shapes, with the defaults and at the largest dt with the crudest
    integrator: it does enter them, and every collision is on a surface the camera does not see
    (``unseen_contacts``): none of a seen one."""
    env = ReachVectorEnv(num_envs=32, table="box", shelf=True, point_cloud=1024, **options)
    r = stress(env, mixed(32, seed=1), 40, seed=3, unseen=env.task.unseen_contacts)
    assert r.raises == 0 and r.violations > 0 and r.unseen == r.violations


def test_a_static_clouds_radii_do_not_shrink_as_the_robot_comes_near():
    """The cloud of a static scene is inflated the same whatever the robot's configuration (a radius that shrank
    near the robot would let it sink between the points), and a start inside it is drawn again: every reset start
    keeps ``SENSED_MARGIN`` from the inflated points."""
    task = ReachTask(table="box", shelf=True, point_cloud=1024)
    state, _ = task.reset(torch.arange(8))
    k = group(task, "cloud")
    near = task.sense(state.scene, state.q).obstacles[k]
    other = task.sense(state.scene, task.ready.expand_as(state.q) * 0.5).obstacles[k]
    torch.testing.assert_close(near.radii, other.radii, rtol=0, atol=0)
    assert float(near.radii[near.active].min()) > 0
    assert bool((task._sensed_clearance(state.q, state.scene) >= SENSED_MARGIN).all())


def test_moving_scenes_report_the_collision_struck_split():
    """A sphere sent at the arm faster than it can retreat: struck (never a collision); the same sphere at rest
    beside a held arm: nothing. struck rows end the episode and are held, never raised on."""
    task = PandaReachTask(moving=1, moving_speed=3.0, trap_fraction=0.0)
    state, _ = task.reset(torch.arange(4))
    k = group(task, "moving")
    points = task.body_points(state.q)
    target = points[:, 6]  # a sphere of link 2, near the shoulder (slow: 1.5 rad/s x 0.3 m)
    start = target + torch.tensor([0.0, 0.0, 0.35])
    velocity = (target - start) / (target - start).norm(dim=-1, keepdim=True) * 3.0
    sphere = Spheres(start[:, None], torch.full((4, 1), 0.06), torch.ones(4, 1, dtype=torch.bool), velocity[:, None])
    sets = list(state.scene.obstacles)
    sets[k] = sphere
    scene = type(state.scene)(state.scene.goal, tuple(sets))
    state = type(state)(state.q, state.qd, scene, state.hold)
    struck = torch.zeros(4, dtype=torch.bool)
    for _ in range(6):
        state, _, _, terminated, info = task.step(state, torch.zeros(4, 3))
        assert not bool(info["collision"].any())
        struck |= info["struck"]
        assert bool((terminated | ~info["struck"]).all())
    assert bool(struck.all())


@pytest.mark.slow
def test_compiled_step_equals_eager_on_a_scene_with_boxes_planes_and_moving_spheres():
    """float32, a plane table, a shelf of boxes, 2 moving spheres: the compiled step (one full graph of the flattened
    state; traced by dynamo, ``backend="eager"``: inductor's code generation of this graph takes minutes here, the
    results are the same) equals the eager step to rounding over 6 steps, and a scene with other obstacles active
    (the shelf gone, one moving sphere) steps in the same graph: no recompilation."""
    task = PandaReachTask(table="plane", shelf=True, moving=2)
    step = CompiledStep(task, backend="eager")
    actions = 2 * torch.rand(8, 8, 3, generator=torch.Generator().manual_seed(0)) - 1
    eager, compiled = (task.reset(torch.arange(8))[0],) * 2
    for t, a in enumerate(actions):
        if t == 5:  # fewer obstacles active: same slots, same shapes
            k = group(task, "shelf")
            sets = list(eager.scene.obstacles)
            sets[k] = tree.rebuild(sets[k], mask=torch.zeros_like(sets[k].active))
            m = group(task, "moving")
            sets[m] = tree.rebuild(sets[m], mask=sets[m].active & (torch.arange(2) == 0))
            eager = compiled = State(eager.q, eager.qd, Scene(eager.scene.goal, tuple(sets)), eager.hold)
            torch._dynamo.config.error_on_recompile = True
        try:
            e, c = task.step(eager, a), step(compiled, a)
        finally:
            torch._dynamo.config.error_on_recompile = False
        torch.testing.assert_close(c.observation, e.observation, rtol=0, atol=1e-5)
        torch.testing.assert_close(c.reward, e.reward, rtol=0, atol=1e-5)
        assert torch.equal(c.info["struck"], e.info["struck"])
        eager, compiled = e.state, c.state
    assert step.fallbacks == 0 and not step.gave_up  # every compiled step was taken whole


@pytest.mark.parametrize(
    ("bad", "error", "message"),
    [
        ({"table": "floor"}, ValueError, "table must be one of"),
        ({"table_height": float("nan")}, ValueError, "table_height"),
        ({"table_thickness": 0.0}, ValueError, "table_thickness"),
        ({"shelf": 1}, TypeError, "shelf must be a bool"),
        ({"shelf_levels": 0}, ValueError, "shelf_levels"),
        ({"shelf_size": (0.7, 0.35)}, ValueError, "shelf_size"),
        ({"shelf_board": 0.5}, ValueError, "shelf_board"),
        ({"shelf_margin": 0.3}, ValueError, "shelf_margin"),
        ({"shelf_depth": (0.1, 0.4)}, ValueError, "shelf_depth"),
        ({"moving": -1}, ValueError, "moving must be an integer >= 0"),
        ({"moving": 1.5}, TypeError, "moving must be an integer"),
        ({"moving_speed": -0.1}, ValueError, "moving_speed"),
        ({"moving_radius": (0.1, 0.05)}, ValueError, "moving_radius"),
        ({"point_cloud": -3}, ValueError, "point_cloud"),
        ({"camera": (0.0, 1.0)}, ValueError, "camera must hold 3"),
        ({"camera": ((0.0, 1.0, 1.0), (0.0, 1.0))}, ValueError, r"camera\[1\] must hold 3"),
        ({"camera": ((0.0, 1.0, 1.0), (0.0, float("nan"), 1.0))}, ValueError, r"camera\[1\]\[1\]"),
        ({"camera": ()}, ValueError, "camera must hold 3"),
        ({"camera": ((0.5, 0.0, 0.3),), "point_cloud": 8}, ValueError, r"camera\[0\] and camera_target must differ"),
        ({"camera_fov": 2.0}, ValueError, "camera_fov"),
    ],
)
def test_bad_scene_options_raise_naming_the_field(bad, error, message):
    with pytest.raises(error, match=message):
        PandaReachTask(**bad)


def test_reset_options_take_obstacle_sets():
    """``options['obstacles']``: sets fill the slot groups of their kind (padded, batch 1 broadcast); a kind without a
    free group, too many obstacles or velocities for a static group raise naming the option; ``centers``/``radii``
    still fill the sphere group."""
    task = PandaReachTask(table="plane", moving=2)
    box_free = Spheres(torch.tensor([[[0.6, 0.4, 0.8]]]), torch.tensor([[0.05]]))
    plane = Planes(torch.tensor([[[0.0, 0.0, 2.0]]]), torch.tensor([[-0.2]]))  # normalized: z >= -0.1
    v = torch.tensor([[[0.0, 0.1, 0.0]]])
    mover = Spheres(torch.tensor([[[0.6, -0.5, 0.9]]]), torch.tensor([[0.05]]), velocities=v)
    state, _ = task.reset(torch.arange(3), {"obstacles": (box_free, plane, mover)})
    spheres, table, moving = state.scene.obstacles
    assert spheres.active.tolist() == [[True] + [False] * 7] * 3
    torch.testing.assert_close(table.offsets[:, 0], torch.full((3,), -0.1))
    assert moving.active[:, 0].all() and not moving.active[:, 1].any()
    torch.testing.assert_close(moving.velocities[:, 0], torch.tensor([[0.0, 0.1, 0.0]] * 3))
    with pytest.raises(ValueError, match=r"options\['obstacles'\]\[1\] \(Boxes\) has no free slot group"):
        task.reset(torch.arange(3), {"obstacles": (box_free, Boxes(torch.zeros(1, 1, 3), torch.ones(1, 1, 3)))})
    with pytest.raises(ValueError, match="holds 2 obstacles; the slot group 'table' has 1"):
        task.reset(torch.arange(3), {"obstacles": Planes(torch.ones(1, 2, 3), torch.zeros(1, 2))})
    static = PandaReachTask()
    with pytest.raises(ValueError, match="has velocities; the slot group 'spheres' is static"):
        static.reset(torch.arange(3), {"obstacles": mover})
    state, _ = task.reset(torch.arange(3), {"centers": [[0.6, 0.4, 0.8]], "radii": [0.05]})
    assert state.scene.spheres.active[:, :2].tolist() == [[True, False]] * 3


def test_gymnasiums_checker_passes_on_a_scene_env():
    from gymnasium.utils.env_checker import check_env

    from torchfabrics.envs import PandaReachEnv

    env = PandaReachEnv(table="box", shelf=True, moving=2)
    assert env.observation_space.shape == (env.task.obs_dim,)
    check_env(env, skip_render_check=True)


def test_the_adversary_searches_each_scene():
    """Hill climbing over open-loop actions on the true shapes: no violation in a static scene (a shelf on a box
    table); in a moving scene its violations exclude the struck episodes, counted apart."""
    from torchfabrics.envs.adversary import hill_climb

    result = hill_climb(PandaReachTask(**SCENES["shelf"]), scenes=2, horizon=8, rounds=1, population=4, seed=0)
    assert result.raises == 0 and result.violations == 0 and result.struck == 0 and result.min_score > 0
    moving = hill_climb(PandaReachTask(**SCENES["moving"]), scenes=2, horizon=8, rounds=1, population=4, seed=0)
    assert moving.raises == 0 and moving.violations == 0 and moving.episodes == 10


def test_render_draws_every_kind():
    """A frame of a scene with spheres, a box table, a shelf, moving spheres and the camera's points; and every kind
    on 2-D and 3-D axes, each drawing something."""
    from matplotlib.figure import Figure

    from torchfabrics.components import Capsules
    from torchfabrics.envs import PandaReachEnv
    from torchfabrics.envs.render import _draw_2d, _draw_3d

    env = PandaReachEnv(render_mode="rgb_array", table="box", shelf=True, moving=2, point_cloud=1024)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (400, 400, 3) and frame.std() > 10
    lo, hi = np.array([-1.0, -1.0, -1.0]), np.array([1.0, 1.0, 1.0])
    shapes = {
        Spheres: {"centers": np.zeros(3), "radii": 0.2, "sizes": 0.2},
        Capsules: {"starts": np.zeros(3), "ends": np.ones(3) * 0.5, "radii": 0.1, "sizes": 0.1},
        Boxes: {"centers": np.zeros(3), "half_extents": np.full(3, 0.3), "rotations": np.eye(3), "sizes": 0.0},
        Planes: {"normals": np.array([0.0, 0.0, 1.0]), "offsets": -0.5, "sizes": 0.0},
        Points: {"points": np.zeros(3), "radii": 0.0, "sizes": 0.0},
    }
    for kind, fields in shapes.items():
        flat = {k: (v[:2] if isinstance(v, np.ndarray) and v.ndim == 1 else v) for k, v in fields.items()}
        if kind is Boxes:
            flat["rotations"] = np.eye(2)
        if kind is Planes:
            flat["normals"] = np.array([0.0, 1.0])
        ax = Figure().add_subplot()
        _draw_2d(ax, kind, flat, lo[:2], hi[:2], False)
        assert len(ax.patches) + len(ax.lines) > 0, kind
        ax3 = Figure().add_subplot(projection="3d")
        _draw_3d(ax3, kind, fields, lo, hi, False)
        assert len(ax3.collections) > 0, kind
