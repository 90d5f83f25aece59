"""The Panda's collision spheres cover its real links: the shipped surface samples of the real collision meshes
(``assets/panda_surface.npz``, from pybullet_data's franka_panda, see ``assets/NOTICE``) lie inside the shipped
spheres at any configuration, so the env's clearance is a lower bound on the real links' clearance; the sphere
fit (``torchfabrics.robots.spheres``) covers simple shapes completely with few spheres that stay near them."""

import math
from importlib.resources import files

import numpy as np
import pytest
import torch
import yaml

from torchfabrics.envs import PandaReachTask
from torchfabrics.envs.policies import greedy
from torchfabrics.envs.rng import episode_key
from torchfabrics.envs.scene import sphere_gaps
from torchfabrics.robots import load_panda, load_spheres, panda_assets, spheres

ASSETS = files("torchfabrics.robots") / "assets"


@pytest.fixture(scope="module")
def panda():
    return load_panda()


@pytest.fixture(scope="module")
def samples():
    """All shipped samples: link names (P,) and points (P, 3) in the link frames."""
    data = spheres.load_samples(ASSETS / "panda_surface.npz")
    names = [link for link, (points, _) in data.items() for _ in range(len(points))]
    return names, torch.cat([points for points, _ in data.values()]), data


def test_shipped_samples(panda, samples):
    """3000 samples on each link that carries spheres, unit normals, well under 1 MB; the samples span the real
    links (the base is 0.23 m long, the hand with open fingers 0.2 m wide)."""
    _, _, data = samples
    assert list(data) == list(dict.fromkeys(panda.spheres.links))
    for points, normals in data.values():
        assert points.shape == normals.shape == (3000, 3)
        torch.testing.assert_close(normals.norm(dim=-1), torch.ones(3000, dtype=torch.float64), rtol=0, atol=1e-3)
    extent = lambda link: (data[link][0].amax(0) - data[link][0].amin(0)).tolist()  # noqa: E731
    assert extent("panda_link0")[0] > 0.22 and extent("panda_hand")[1] > 0.2
    assert (ASSETS / "panda_surface.npz").stat().st_size < 500_000


def test_samples_are_inside_the_spheres_at_random_configurations(panda, samples):
    """(a) Every shipped sample, moved by the kinematics to 32 random configurations within the limits (and the
    ready pose), is inside some shipped sphere: fraction outside <= 0.1 %, none outside by more than 5 mm
    (measured: none outside; the 18 spheres this replaced left 44 % outside, by up to 82 mm)."""
    names, points, _ = samples
    g = torch.Generator().manual_seed(0)
    q = panda.lower + (panda.upper - panda.lower) * torch.rand(32, 7, generator=g, dtype=torch.float64)
    q = torch.cat([panda.ready[None], q])
    world = panda.points(names, points)(q).view(q.shape[0], -1, 3)  # (B, P, 3)
    centers = panda.collision_points()(q).view(q.shape[0], -1, 3)  # (B, S, 3)
    outside = (torch.cdist(world, centers) - panda.sphere_radii).amin(-1)  # (B, P): > 0 outside every sphere
    fraction, worst = float((outside > 0).double().mean()), float(outside.max())
    print(f"Panda cover: {fraction:.2%} of the samples outside every sphere, worst {1000 * worst:.1f} mm")
    assert fraction <= 1e-3 and worst <= 0.005
    assert worst < 0  # in fact every sample is inside (the fit puts each one in a sphere of its own link)


def test_env_clearance_is_a_lower_bound_on_the_real_links(samples):
    """(b) Along a greedy PandaReach-v0 rollout (16 episodes, traps included, 40 steps) the env's
    ``min_clearance`` is <= the clearance of the real links (their samples) to the obstacles at every state, and
    the real links never enter an obstacle (measured: closest 5.5 cm); the link spheres' obstacle clearance is
    <= the real links' also at random states with obstacles touching or entering the real links."""
    names, points, _ = samples
    task = PandaReachTask(dtype=torch.float64)
    keys = episode_key(torch.arange(16), torch.zeros(16, dtype=torch.int64))
    state, _ = task.reset(keys)
    scene, body = state.scene, task.robot.points(names, points)
    assert bool(scene.mask[:, 0].any() & ~scene.mask[:, 0].all())  # traps and open scenes
    closest, slack = math.inf, math.inf
    for _ in range(40):
        state, _, _, _, info = task.step(state, greedy(task, state))
        world = body(state.q).view(16, -1, 3)
        real = sphere_gaps(world, scene.centers, scene.radii, scene.mask).flatten(1).amin(-1)  # (B,), m
        assert bool((info["min_clearance"] <= real).all())
        closest, slack = min(closest, float(real.min())), min(slack, float((real - info["min_clearance"]).min()))
    print(f"real links: closest {closest:.3f} m to an obstacle; the env's clearance at least {slack:.3f} m lower")
    assert closest > 0
    # and where the arm touches or enters obstacles: random configurations, obstacles next to the real links
    g = torch.Generator().manual_seed(2)
    B = 64
    q = task.lower + (task.upper - task.lower) * torch.rand(B, 7, generator=g, dtype=torch.float64)
    world = body(q).view(B, -1, 3)
    near = world[torch.arange(B)[:, None], torch.randint(0, world.shape[1], (B, 8), generator=g)]  # (B, 8, 3)
    radii = 0.05 + 0.05 * torch.rand(B, 8, generator=g, dtype=torch.float64)
    centers = near + (radii[..., None] + 0.14 * torch.rand(B, 8, 1, generator=g, dtype=torch.float64) - 0.02) * (
        torch.nn.functional.normalize(torch.randn(B, 8, 3, generator=g, dtype=torch.float64), dim=-1)
    )  # surfaces from 2 cm inside to 12 cm outside a real link's surface point (in a random direction)
    mask = torch.ones(B, 8, dtype=torch.bool)
    real = sphere_gaps(world, centers, radii, mask).amin(1)  # (B, 8): each obstacle's gap to the real links
    spheres_gap = sphere_gaps(task.body_points(q), centers, radii, mask, task.sphere_radii).amin(1)
    assert 0.1 < float((real < 0).double().mean()) < 0.9  # obstacles entering and clear of the real links
    assert bool((spheres_gap <= real).all())


def capsule(count: int, radius: float, length: float, seed: int = 0):
    """Area-uniform samples (points, outward normals) on a capsule along x: a cylinder of ``length`` with
    hemispherical caps of ``radius``."""
    rng = np.random.default_rng(seed)
    side = rng.random(count) < length / (length + 2 * radius)  # areas 2 pi r L and 4 pi r^2
    direction = rng.normal(size=(count, 3))
    direction /= np.linalg.norm(direction, axis=-1, keepdims=True)
    x = rng.uniform(-length / 2, length / 2, count)
    axial = np.where(side, x, np.sign(direction[:, 0]) * length / 2)
    normals = np.where(side[:, None], direction * [0, 1, 1], direction)
    normals /= np.linalg.norm(normals, axis=-1, keepdims=True)
    return np.stack([axial, 0 * x, 0 * x], -1) + radius * normals, normals


def box(count: int, half, seed: int = 0):
    """Area-uniform samples (points, outward normals) on the surface of the box [-half, half]."""
    rng = np.random.default_rng(seed)
    half = np.asarray(half, dtype=np.float64)
    areas = np.array([half[1] * half[2], half[0] * half[2], half[0] * half[1]])
    axis = rng.choice(3, size=count, p=areas / areas.sum())
    sign = rng.choice([-1.0, 1.0], size=count)
    points = rng.uniform(-half, half, (count, 3))
    points[np.arange(count), axis] = sign * half[axis]
    normals = np.zeros((count, 3))
    normals[np.arange(count), axis] = sign
    return points, normals


@pytest.mark.parametrize(
    "shape, margin, most",
    [("capsule", 0.02, 5), ("capsule", 0.04, 4), ("box", 0.02, 12), ("box", 0.04, 4)],
)
def test_fit_covers_simple_shapes(shape, margin, most):
    """(c) Every sample of a capsule (r = 5 cm, 30 cm long) or a box (20 x 10 x 6 cm) is inside a fitted sphere,
    with a bounded count (measured: capsule 4 / 3, box 10 / 3 spheres at margin 2 / 4 cm), and no sphere reaches
    more than ``margin`` past the shape (measured 19.9 / 39.5 mm and 22.1 / 40.0 mm)."""
    points, normals = capsule(1500, 0.05, 0.3) if shape == "capsule" else box(1500, (0.1, 0.05, 0.03))
    centers, radii = spheres.fit_spheres(points, normals, margin=margin)
    p = torch.as_tensor(points)
    # 100 % covered, each sample inside by the fit's stated slack (half of it: cdist rounds its own way)
    assert bool(((torch.cdist(p, centers) <= radii - 0.5 * spheres.cover_slack(p)).any(-1)).all())
    print(f"{shape}, margin {margin}: {len(radii)} spheres")
    assert 1 <= len(radii) <= most
    if shape == "capsule":  # distance from the axis segment + radius - capsule radius
        axis = torch.stack([centers[:, 0].clamp(-0.15, 0.15), 0 * radii, 0 * radii], -1)
        reach = (centers - axis).norm(dim=-1) + radii - 0.05
    else:  # the farthest point of each sphere from the box (on 2000 directions)
        u = torch.nn.functional.normalize(torch.randn(2000, 3, dtype=torch.float64), dim=-1)
        x = centers[:, None] + radii[:, None, None] * u  # (S, 2000, 3)
        half = torch.tensor([0.1, 0.05, 0.03], dtype=torch.float64)
        reach = (x - torch.maximum(torch.minimum(x, half), -half)).norm(dim=-1).amax(-1)
    print(f"reach past the shape: {1000 * float(reach.max()):.1f} mm")
    # + 3 mm: the inscribed balls are inscribed among the samples (~7 mm apart), not the true surface
    assert float(reach.max()) <= margin + 3e-3


def test_shipped_yaml_is_the_fit_of_the_shipped_samples(panda, samples):
    """The shipped YAML holds the fit of the shipped samples (one link refitted here: the last link), written so
    that each sphere contains the fitted one (centers rounded, radii rounded up)."""
    _, _, data = samples
    centers, radii = spheres.fit_spheres(*data["panda_link7"], panda_assets.MARGIN, panda_assets.PAD)
    on_link = [i for i, link in enumerate(panda.spheres.links) if link == "panda_link7"]
    shipped_c, shipped_r = panda.spheres.centers[on_link], panda.spheres.radii[on_link]
    assert len(on_link) == len(radii)
    torch.testing.assert_close(shipped_c, centers, rtol=0, atol=5e-5)
    assert bool(((centers - shipped_c).norm(dim=-1) + radii <= shipped_r + 1e-12).all())


def test_yaml_round_trip_contains_the_spheres(panda):
    """``spheres_yaml`` -> ``load_spheres``: every written sphere contains its unrounded original."""
    g = torch.Generator().manual_seed(1)
    fitted = {
        "panda_link3": (torch.rand(3, 3, generator=g, dtype=torch.float64) / 7, torch.full((3,), 0.051234567)),
        "panda_hand": (-torch.rand(2, 3, generator=g, dtype=torch.float64) / 7, torch.full((2,), 0.0300001)),
    }
    text = spheres.spheres_yaml(fitted, [("panda_hand", "panda_link3")], "a header\nof two lines")
    assert text.startswith("# a header\n# of two lines\n")
    loaded = load_spheres(yaml.safe_load(text), panda.chain)
    centers = torch.cat([c for c, _ in fitted.values()])
    radii = torch.cat([r for _, r in fitted.values()]).double()
    assert loaded.links == ("panda_link3",) * 3 + ("panda_hand",) * 2 and loaded.pairs.shape == (6, 2)
    assert bool(((loaded.centers - centers).norm(dim=-1) + radii <= loaded.radii + 1e-12).all())
    assert float((loaded.radii - radii).max()) < 2e-4
