"""Report: scenes as robots meet them, as the README's Markdown tables (the Panda reaching fabric, float32 for cost,
float64 for the behaviour).

1. Cost of what exists vs what is near (B = 1024, eager and ``tf.compile``, compiled with ``capacity`` = 16 slots per
   set where there is an activation distance): 5 spheres near the arm; the same 5 and 95 spread over the room (2-3 m
   away); the 5 and a 1,000-point cloud spread over the room; the largest change of qdd the far obstacles make, and
   the dense evaluation (no activation distance) for comparison.
2. The default activation distance: reaching with balls near the path for none (every pair), 0.2, 0.3 and 0.5 m.
3. Moving obstacles: the Panda at rest at its goal, a sphere approaching one of its link spheres from a random
   direction at 0.1, 0.5 and 1.0 m/s until it stops where that sphere's center was (it must give way), rolled out
   for 3 s of safe steps. The fabric is given the obstacle's velocity, or told it stands still (its position updated
   every step). A case that ends with the obstacle in a link sphere is *unavoidable* when no joint velocity within the
   fabric's speed limit (|qd| <= ``speed``) opens the gaps of every link sphere within 5 mm of the ball as fast as the
   ball closes them (certified, ``cannot_escape``: a sphere whose escape speed is below the ball's, a ball wedged
   between links, one pressing on the shoulder's spheres around joint 1's axis), it touches the base, or a joint is
   within 0.05 rad of its limit; else *avoidable*.
4. Crossing balls: the Panda reaching from its ready pose to random targets while 2-4 balls cross its path, given
   their velocities or told they stand still: targets reached without a collision, collisions split as in 3.
5. A moving goal: the TCP traces a circle (radius 0.1 m, period 4 s) as a ``Goal`` with its velocity and acceleration;
   tracking error after the first period, with the reaching fabric's attractor and with a stiffer one for
   trajectory following (near weight m_hi = 10, gain k = 10).
6. The guarantee harness on every env scene (``SCENES``) of PandaReach-v0 and Reach-v0.

    python -m bench.bench_scenes [--cases 1000] [--batch 1024] [--no-compile] [--sections cost activation ...]
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import time

import torch
from torch import Tensor

import torchfabrics as tf
from torchfabrics.checks import unchecked
from torchfabrics.components import Goal, Points, Spheres
from torchfabrics.integrate import Safety, safe_step
from torchfabrics.maps import linearize
from torchfabrics.presets import SAFE_DT, ReachingFabric, reaching_fabric
from torchfabrics.robots import load_panda

from .timing import medians


def near_and_far(panda, B: int, dtype, seed: int = 0):
    """States near the ready pose, goals, 5 spheres 15-35 cm from the arm (those within 3 cm of it masked), 95
    spheres and 1,000 points 2-3 m away."""
    g = torch.Generator().manual_seed(seed)
    D = torch.float64
    q = (panda.ready + 0.1 * torch.randn(B, 7, generator=g, dtype=D)).clamp(panda.lower + 0.05, panda.upper - 0.05)
    qd = 0.5 * torch.randn(B, 7, generator=g, dtype=D)
    goal = panda.end_effector()(q).view(B, 3) + 0.1
    points = panda.collision_points()(q).view(B, -1, 3)
    which = torch.randint(0, points.shape[1], (B, 5), generator=g)
    away = torch.nn.functional.normalize(torch.randn(B, 5, 3, generator=g, dtype=D), dim=-1)
    centers = torch.take_along_dim(points, which[..., None], 1) + away * (0.15 + 0.2 * torch.rand(B, 5, 1, generator=g))
    gap = (torch.cdist(centers, points) - panda.sphere_radii - 0.05).amin(-1)
    near = Spheres(centers, torch.full((B, 5), 0.05, dtype=D), gap > 0.03)

    def room(k: int) -> torch.Tensor:
        u = torch.nn.functional.normalize(torch.randn(B, k, 3, generator=g, dtype=D), dim=-1)
        return u * (2.0 + torch.rand(B, k, 1, generator=g, dtype=D)) + torch.tensor([0.0, 0.0, 0.5], dtype=D)

    far = Spheres(room(95), torch.full((B, 95), 0.05, dtype=D))
    cloud = Points(room(1000))
    cast = lambda t: t.to(dtype)  # noqa: E731
    sets = {name: tf.tree.map_tensors(lambda t: t.to(dtype) if t.is_floating_point() else t, s)
            for name, s in {"near": near, "far": far, "cloud": cloud}.items()}
    return cast(q), cast(qd), cast(goal), sets


CAPACITY = 16  # the compiled fabric's obstacle slots per set and state (eager: as many as the most crowded row needs)


def cost(B: int, compile_too: bool) -> None:
    panda = load_panda()
    dtype = torch.float32
    q, qd, goal, sets = near_and_far(panda, B, dtype)
    scenes = {"5 spheres near": sets["near"], "+ 95 far": (sets["near"], sets["far"]),
              "+ a 1,000-point cloud": (sets["near"], sets["cloud"])}
    print(f"| Panda reaching fabric, B = {B} | activation | eager (us/state) | ratio to 5 | "
          + ("compiled (us/state) | ratio to 5 | " if compile_too else "") + "max |qdd change| / |qdd| |")
    print("|---|---:|---:|---:|" + ("---:|---:|" if compile_too else "") + "---:|")
    for activation in (None, 0.3):
        config = dataclasses.replace(ReachingFabric(), activation=activation)
        fabric = reaching_fabric(panda, config).to(dtype)
        capacity = None if activation is None else CAPACITY  # a graph evaluates every slot, or a fixed number
        fast = reaching_fabric(panda, dataclasses.replace(config, capacity=capacity)).to(dtype)
        compiled = tf.compile(fast) if compile_too else None
        base, base_c, reference = None, None, None
        for name, obstacles in scenes.items():
            with torch.no_grad():
                qdd = fabric(q, qd, goal=goal, obstacles=obstacles)
                reference = qdd if reference is None else reference
                change = float(((qdd - reference).norm(dim=-1) / reference.norm(dim=-1)).max())
                eager = medians(lambda f=fabric, o=obstacles: f(q, qd, goal=goal, obstacles=o), 3.0)[1] / B
                base = eager if base is None else base
                cells = [name, "none" if activation is None else f"{activation} m", f"{1e6 * eager:.1f}",
                         f"{eager / base:.2f}"]
                if compiled is not None:
                    for _ in range(2):
                        compiled(q, qd, goal=goal, obstacles=obstacles)  # the first call is eager, the second compiles
                    fast = medians(lambda c=compiled, o=obstacles: c(q, qd, goal=goal, obstacles=o), 3.0)[1] / B
                    base_c = fast if base_c is None else base_c
                    cells += [f"{1e6 * fast:.1f}", f"{fast / base_c:.2f}"]
            print("| " + " | ".join([*cells, f"{change:.1e}"]) + " |", flush=True)


def activation_choice(cases: int = 64, seconds: float = 8.0) -> None:
    """Reaching with balls near the path (the Panda from its ready pose to random reachable targets, two balls of
    r 6 cm placed 10-14 cm off the straight TCP path) for activation distances from none (the paper's barrier, every
    pair) to 0.5 m: targets reached within 1 mm at ``seconds``, median error, the smallest clearance and the cost of one
    evaluation (the eager per-state time at B = ``cases``, float64)."""
    panda = load_panda()
    D = torch.float64
    g = torch.Generator().manual_seed(3)
    target_q = (panda.ready + 0.5 * (2 * torch.rand(cases, 7, generator=g, dtype=D) - 1)).clamp(panda.lower + 0.2,
                                                                                               panda.upper - 0.2)
    goal = panda.end_effector()(target_q).view(cases, 3)
    q0 = panda.ready[None].expand(cases, 7).clone()
    start = panda.end_effector()(q0).view(cases, 3)
    along = torch.tensor([0.35, 0.65], dtype=D)
    off = torch.nn.functional.normalize(torch.randn(cases, 2, 3, generator=g, dtype=D), dim=-1)
    centers = start[:, None] + along[:, None] * (goal - start)[:, None] + off * (0.10 + 0.04 * torch.rand(
        cases, 2, 1, generator=g, dtype=D))
    radii = torch.full((cases, 2), 0.06, dtype=D)
    clear = torch.stack([Spheres(centers, radii).signed_distance(panda.collision_points()(q).view(cases, -1, 3),
                                                                 panda.sphere_radii).amin(1) for q in (q0, target_q)])
    obstacles = Spheres(centers, radii, clear.amin(0) > 0.02)  # (balls on the start or the target pose masked)
    print(f"\n| activation distance | targets within 1 mm at {seconds:.0f} s | median error (mm) | smallest clearance "
          f"(mm) | eager evaluation (us/state, B = {cases}) |")
    print("|---|---:|---:|---:|---:|")
    for activation in (None, 0.2, 0.3, 0.5):
        fabric = reaching_fabric(panda, dataclasses.replace(ReachingFabric(), activation=activation)).to(D)
        qs, _ = tf.rollout(fabric, q0, torch.zeros_like(q0), SAFE_DT, int(seconds / SAFE_DT), "semi_implicit",
                           goal=goal, obstacles=obstacles)
        error = (panda.end_effector()(qs[:, -1]).view(cases, 3) - goal).norm(dim=-1)
        y = panda.collision_points()(qs.reshape(-1, 7)).reshape(cases, -1, 3)  # every state, (cases, T S, 3)
        nearest = obstacles.signed_distance(y, panda.sphere_radii.repeat(qs.shape[1])).min()
        with torch.no_grad():
            state = (qs[:, 20], torch.zeros_like(q0))
            per = medians(lambda f=fabric, s=state: f(*s, goal=goal, obstacles=obstacles), 2.0)[1] / cases
        name = "none (every pair)" if activation is None else f"{activation} m"
        print(f"| {name} | {int((error < 1e-3).sum())} / {cases} | {1e3 * float(error.median()):.3f} | "
              f"{1e3 * float(nearest):.1f} | {1e6 * per:.0f} |", flush=True)


NEAR = 0.005  # m: the link spheres within this of the ball are the body it must get away from


def cannot_escape(opening: Tensor, closing: Tensor, near: Tensor, limit: float, iterations: int = 2000) -> Tensor:
    """(R,) bool, certified: no joint velocity |qd| <= ``limit`` opens every ``near`` (R, S) gap, gap_s' = opening_s .
    qd - closing_s ((R, n, S), (R, S)). By the minimax theorem max_qd min_s gap_s' = min over weights lambda on the
    near spheres (a simplex) of limit |opening lambda| - closing . lambda; every lambda bounds it from above, so a
    negative value at any lambda (found by exponentiated gradient) proves it (one sphere, lambda = e_s: its escape
    speed limit |J^T n| below the ball's; two opposed spheres: the ball wedged between them)."""
    lam = near.to(opening.dtype) / near.sum(-1, keepdim=True).clamp_min(1)  # none near: lambda = 0, never certified
    best = torch.full(near.shape[:1], math.inf, dtype=opening.dtype)
    for k in range(iterations):
        v = torch.einsum("rjs,rs->rj", opening, lam)
        norm = v.norm(dim=-1, keepdim=True)
        best = torch.minimum(best, limit * norm[:, 0] - (closing * lam).sum(-1))
        grad = limit * torch.einsum("rjs,rj->rs", opening, v / norm.clamp_min(1e-12)) - closing
        step = 0.5 / math.sqrt(1 + k) * grad / grad.abs().amax(-1, keepdim=True).clamp_min(1e-12)
        lam = torch.where(near, lam * torch.exp(-step), 0.0)
        lam = lam / lam.sum(-1, keepdim=True).clamp_min(1e-300)
    return near.any(-1) & (best < 0)


def cannot_avoid(panda, q: Tensor, balls: Spheres, limit: float) -> Tensor:
    """(R,) bool: the arm at q (R, 7), struck by the nearest of ``balls`` (R rows, with their true velocities), could
    not have got away: it touches the base, a joint is within 0.05 rad of its limit, or no joint velocity within
    ``limit`` opens every link sphere's gap within ``NEAR`` of the ball (``cannot_escape``)."""
    points_map, radii = panda.collision_points(), panda.sphere_radii
    movable, R = points_map.frames > 0, q.shape[0]
    y = points_map(q).view(R, -1, 3)
    gaps = balls.signed_distance(y, radii)  # (R, S, K)
    rows = torch.arange(R)
    k = torch.where(movable[:, None], gaps, math.inf).amin(1).argmin(-1)  # the ball nearest the links
    c, v, gap = balls.centers[rows, k], balls.velocities[rows, k], gaps[rows, :, k]
    near = movable & (gap < NEAR)  # (R, S): the link spheres the ball touches
    n = torch.nn.functional.normalize(y - c[:, None], dim=-1)  # (R, S, 3) from the ball
    J = linearize(points_map, q, torch.zeros_like(q)).J.dense().view(R, -1, 3, 7)
    opening = torch.einsum("rsk,rskj->rjs", n, J)  # (R, 7, S): d gap_s / d qd
    closing = (n * v[:, None]).sum(-1)  # (R, S): the ball's speed toward each sphere
    margin = torch.minimum(q - panda.lower, panda.upper - q).amin(-1)
    base = (gaps[:, ~movable] <= 0).flatten(1).any(-1)
    return base | (margin < 0.05) | cannot_escape(opening, closing, near, limit)


def approaching(panda, fabric, B: int, speed: float, given: bool, seed: int, steps: int = 60):
    """Section 3's cases for one speed: (penetrated or overrun (B,), unavoidable (B,), min clearance of the rest)."""
    D = torch.float64
    g = torch.Generator().manual_seed(seed)
    points_map, radii = panda.collision_points(), panda.sphere_radii
    movable = points_map.frames > 0
    q = (panda.ready + 0.3 * (2 * torch.rand(B, 7, generator=g, dtype=D) - 1)).clamp(panda.lower + 0.1,
                                                                                    panda.upper - 0.1)
    choices = torch.nonzero(movable).flatten()
    target = choices[torch.randint(0, len(choices), (B,), generator=g)]
    u = torch.nn.functional.normalize(torch.randn(B, 3, generator=g, dtype=D), dim=-1)
    r = 0.05 + 0.05 * torch.rand(B, generator=g, dtype=D)
    # the ball stops where the sphere was, at a step's end: within every step it moves as the fabric is told (a
    # ball halting mid-step would decelerate without telling it)
    stop = torch.ceil((radii[target] + r + 0.6) / speed / SAFE_DT) * SAFE_DT
    travel = speed * stop
    start = points_map(q).view(B, -1, 3)[torch.arange(B), target] + u * travel[:, None]
    velocity = -u * speed
    goal = panda.end_effector()(q).view(B, 3)
    position = lambda t: start + velocity * torch.clamp(torch.as_tensor(t, dtype=D), max=stop)[:, None]  # noqa: E731
    qd = torch.zeros_like(q)
    hit, unavoidable = torch.zeros(B, dtype=torch.bool), torch.zeros(B, dtype=torch.bool)
    nearest = torch.full((B,), math.inf, dtype=D)
    first, limit = None, float(fabric.speed.speed)
    for i in range(steps):
        t = i * SAFE_DT
        alive = ~hit
        moving = torch.where((t < stop)[:, None], velocity, torch.zeros_like(velocity))
        obstacles = Spheres(position(t)[:, None], r[:, None], alive[:, None], moving[:, None] if given else None)
        with unchecked():
            q, qd, first, report = safe_step(fabric, q, qd, SAFE_DT, "semi_implicit", Safety(),
                                             first if given else None, goal=goal, obstacles=obstacles)
        truth = Spheres(position(t + SAFE_DT)[:, None], r[:, None], velocities=moving[:, None])  # as it moves
        gap = torch.where(movable, truth.signed_distance(points_map(q).view(B, -1, 3), radii)[..., 0], math.inf)
        new = alive & ((gap.amin(-1) <= 0) | (report.overrun if report.overrun is not None else False))
        if bool(new.any()):
            idx = torch.nonzero(new).flatten()
            unavoidable[idx] = cannot_avoid(panda, q[idx], tf.tree.take(truth, idx, B), limit)
        nearest = torch.minimum(nearest, torch.where(alive & ~new, gap.amin(-1), math.inf))
        hit |= new
    return hit, unavoidable, nearest


def moving_obstacles(cases: int) -> None:
    panda = load_panda()
    fabric = reaching_fabric(panda).to(torch.float64)
    print("\n| obstacle speed | the fabric is | cases | penetrations: avoidable | unavoidable | closest approach of "
          "the rest (mm) | time (s) |")
    print("|---:|---|---:|---:|---:|---:|---:|")
    for speed in (0.1, 0.5, 1.0):
        for given in (True, False):
            start = time.perf_counter()
            hit, unavoidable, nearest = approaching(panda, fabric, cases, speed, given, seed=1)
            rest = nearest[~hit]
            closest = f"{1e3 * float(rest.min()):.1f}" if len(rest) else "-"
            told = "given the velocity" if given else "told it stands still"
            cells = [f"{speed} m/s", told, cases, int((hit & ~unavoidable).sum()), int((hit & unavoidable).sum())]
            print("| " + " | ".join(map(str, [*cells, closest, f"{time.perf_counter() - start:.0f}"])) + " |",
                  flush=True)


def crossing(cases: int = 256, seconds: float = 8.0) -> None:
    """A reaching task with 2-4 crossing balls (r 5-8 cm, 0.1-0.5 m/s on straight lines, each crossing the straight
    TCP path from the ready pose to a random reachable target at 0.5-3 s; balls on the start pose masked), given the
    balls' velocities or told they stand still: targets reached within 1 cm at ``seconds`` without a collision, and the
    collisions (link spheres entered, or overrun) split as in section 3."""
    panda, D = load_panda(), torch.float64
    fabric = reaching_fabric(panda).to(D)
    points_map, radii = panda.collision_points(), panda.sphere_radii
    movable, limit = points_map.frames > 0, float(fabric.speed.speed)
    g = torch.Generator().manual_seed(5)
    B, K = cases, 4
    target_q = (panda.ready + 0.5 * (2 * torch.rand(B, 7, generator=g, dtype=D) - 1)).clamp(panda.lower + 0.2,
                                                                                           panda.upper - 0.2)
    goal = panda.end_effector()(target_q).view(B, 3)
    q0 = panda.ready[None].expand(B, 7).clone()
    start = panda.end_effector()(q0).view(B, 3)
    on_path = start[:, None] + (0.2 + 0.6 * torch.rand(B, K, 1, generator=g, dtype=D)) * (goal - start)[:, None]
    when = 0.5 + 2.5 * torch.rand(B, K, 1, generator=g, dtype=D)
    v = torch.nn.functional.normalize(torch.randn(B, K, 3, generator=g, dtype=D), dim=-1) * (
        0.1 + 0.4 * torch.rand(B, K, 1, generator=g, dtype=D))
    c0, r = on_path - v * when, 0.05 + 0.03 * torch.rand(B, K, generator=g, dtype=D)
    count = torch.randint(2, K + 1, (B, 1), generator=g)
    clear = Spheres(c0, r).signed_distance(points_map(q0).view(B, -1, 3), radii).amin(1)  # (B, K) at the start
    used = (torch.arange(K) < count) & (clear > 0.05)
    print(f"\n| crossing balls ({seconds:.0f} s, {B} cases) | the fabric is | balls per case | reached within 1 cm, "
          "no collision | collisions: avoidable | unavoidable | time (s) |")
    print("|---|---|---:|---:|---:|---:|---:|")
    for given in (True, False):
        begin = time.perf_counter()
        q, qd, first = q0.clone(), torch.zeros_like(q0), None
        hit, unavoidable = torch.zeros(B, dtype=torch.bool), torch.zeros(B, dtype=torch.bool)
        for i in range(int(round(seconds / SAFE_DT))):
            t, alive = i * SAFE_DT, ~hit
            balls = Spheres(c0 + v * t, r, used & alive[:, None], v if given else None)
            with unchecked():
                q, qd, first, report = safe_step(fabric, q, qd, SAFE_DT, "semi_implicit", Safety(),
                                                 first if given else None, goal=goal, obstacles=balls)
            truth = Spheres(c0 + v * (t + SAFE_DT), r, used, v)  # the balls as they move
            gap = truth.signed_distance(points_map(q).view(B, -1, 3), radii)[:, movable]  # (B, S', K)
            new = alive & ((gap.flatten(1).amin(-1) <= 0) | (report.overrun if report.overrun is not None else False))
            if bool(new.any()):
                idx = torch.nonzero(new).flatten()
                unavoidable[idx] = cannot_avoid(panda, q[idx], tf.tree.take(truth, idx, B), limit)
            hit |= new
        error = (panda.end_effector()(q).view(B, 3) - goal).norm(dim=-1)
        told = "given the velocities" if given else "told they stand still"
        cells = ["Panda, reaching_fabric", told, f"{float(used.sum(-1).double().mean()):.1f}",
                 f"{int(((error < 0.01) & ~hit).sum())} / {B}", int((hit & ~unavoidable).sum()),
                 int((hit & unavoidable).sum()), f"{time.perf_counter() - begin:.0f}"]
        print("| " + " | ".join(map(str, cells)) + " |", flush=True)


TRACKING = ReachingFabric(attractor_near_weight=10.0, attractor_gain=10.0)  # a stiffer attractor for following


def moving_goal(radius: float = 0.1, period: float = 4.0, seconds: float = 12.0) -> None:
    """The TCP tracks a circle in a vertical plane in front of the Panda: error after the first period."""
    print(f"\n| moving goal: circle r = {radius} m, period {period} s, dt = {SAFE_DT} | tracking error after the first "
          "period: mean (mm) | max (mm) |")
    print("|---|---:|---:|")
    for name, config in (("reaching_fabric (defaults)", ReachingFabric()), ("m_hi = 10, k = 10", TRACKING)):
        mean, most = _track(config, radius, period, seconds)
        print(f"| Panda TCP, {name} | {mean:.2f} | {most:.2f} |", flush=True)


def _track(config: ReachingFabric, radius: float, period: float, seconds: float) -> tuple[float, float]:
    panda = load_panda()
    D = torch.float64
    fabric = reaching_fabric(panda, config, obstacles=False).to(D)
    q = panda.ready[None].clone()
    center = panda.end_effector()(q).view(1, 3) - torch.tensor([[0.0, radius, 0.0]], dtype=D)
    w = 2 * math.pi / period

    def goal(t: float) -> Goal:
        c, s = math.cos(w * t), math.sin(w * t)
        offset = torch.tensor([[0.0, radius * c, radius * s]], dtype=D)
        velocity = torch.tensor([[0.0, -radius * w * s, radius * w * c]], dtype=D)
        acceleration = torch.tensor([[0.0, -radius * w * w * c, -radius * w * w * s]], dtype=D)
        return Goal(center + offset, velocity, acceleration)

    qd, errors, first = torch.zeros_like(q), [], None
    steps = int(seconds / SAFE_DT)
    for i in range(steps):
        q, qd, first, _ = safe_step(fabric, q, qd, SAFE_DT, "rk4", Safety(), first, goal=goal(i * SAFE_DT))
        t = (i + 1) * SAFE_DT
        errors.append((t, float((panda.end_effector()(q).view(1, 3) - goal(t).position).norm())))
    after = [e for t, e in errors if t >= period]
    return 1e3 * sum(after) / len(after), 1e3 * max(after)


SCENES = {  # the env scene options the harness runs (PandaReach-v0 and Reach-v0)
    "default (spheres, traps)": {},
    "table (plane)": {"table": "plane"},
    "table (box) + shelf": {"table": "box", "shelf": True},
    "point cloud (1,024 points) of table + shelf": {"table": "box", "shelf": True, "point_cloud": 1024},
    "point cloud (4 cameras around x 1,024 points) of table + shelf": {
        "table": "box", "shelf": True, "point_cloud": 1024, "camera_target": (0.0, 0.0, 0.3),
        "camera": ((-1.0, 0.0, 1.3), (1.0, 0.0, 1.3), (0.0, -1.0, 1.3), (0.0, 1.0, 1.3)),
    },
    "3 moving spheres, up to 0.3 m/s": {"moving": 3, "moving_speed": 0.3},
    "3 moving spheres, up to 1.0 m/s": {"moving": 3, "moving_speed": 1.0},
}


def harness_scenes(envs: int = 256, steps: int = 400, only: str = "") -> None:
    """The guarantee harness (``envs.harness.stress``: uniform, bang-bang and adversarial actions, autoreset) on
    each scene of PandaReach-v0 and Reach-v0 (the UR5-like arm): violations of the true geometry (link spheres, which
    cover the links, against the exact shapes; with a point cloud the fabric sees only the table and the points, and
    the violations of surfaces the camera does not see are counted apart (``RobotReachTask.unseen_contacts``): a 16th
    of the steps, its env step costs about 7-30 times more), struck steps
    (moving spheres it could not escape), fabric raises, the smallest clearance and the largest joint speed; and
    the true body (``envs.surfaces.LinkSurfaces``: the Panda's real collision meshes, the UR5-like arm's collision
    shapes, as surface samples against the exact shapes at every step's end): its violations (not struck) and its
    smallest clearance."""
    from torchfabrics.envs import PandaReachVectorEnv, ReachVectorEnv
    from torchfabrics.envs.harness import stress
    from torchfabrics.envs.policies import mixed
    from torchfabrics.envs.surfaces import LinkSurfaces

    print("\n| env | scene | env steps | violations (of unseen surfaces) / raises | struck | min clearance (mm) "
          "| true body: violations, min clearance (mm) | max joint speed (rad/s) | time (s) |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|")
    for name, env_class in (("PandaReach-v0", PandaReachVectorEnv), ("Reach-v0 (UR5-like)", ReachVectorEnv)):
        for scene, options in SCENES.items():
            if only not in scene:
                continue
            start = time.perf_counter()
            n, t = (envs // 4, steps // 4) if "point_cloud" in options else (envs, steps)  # a cloud costs ~20x
            env = env_class(num_envs=n, **options)
            unseen = env.task.unseen_contacts if "point_cloud" in options else None  # what the camera does not see
            r = stress(env, mixed(n, seed=1), t, seed=3, unseen=unseen, surfaces=LinkSurfaces.of(env.task))
            violations = f"{r.violations}" if unseen is None else f"{r.violations} ({r.unseen})"
            true = f"{r.surface_violations}, {1e3 * r.min_surface_clearance:.1f}"
            cells = [name, scene, f"{r.steps:,}", f"{violations} / {r.raises}", r.struck,
                     f"{1e3 * r.min_clearance:.1f}", true, f"{r.max_speed:.1f}", f"{time.perf_counter() - start:.0f}"]
            print("| " + " | ".join(map(str, cells)) + " |", flush=True)


SECTIONS = ["cost", "activation", "moving", "crossing", "goal", "harness"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=1000)
    parser.add_argument("--batch", type=int, default=1024)
    parser.add_argument("--no-compile", action="store_true")
    parser.add_argument("--sections", nargs="+", choices=SECTIONS, default=SECTIONS, help="which tables (all)")
    parser.add_argument("--scenes", default="", help="harness: only the scenes whose name holds this")
    args = parser.parse_args()
    torch.set_num_threads(1)
    run = {
        "cost": lambda: cost(args.batch, not args.no_compile),
        "activation": activation_choice,
        "moving": lambda: moving_obstacles(args.cases),
        "crossing": crossing,
        "goal": moving_goal,
        "harness": lambda: harness_scenes(only=args.scenes),
    }
    for name in args.sections:
        run[name]()


if __name__ == "__main__":
    main()
