"""The true body's clearance: samples of a robot's link surfaces against the exact obstacle shapes.

The envs measure the link spheres, which cover the links, so their clearance is a lower bound on the true body's.
``LinkSurfaces`` measures the surfaces themselves (the Panda's real collision meshes, a URDF robot's own collision
shapes: ``RobotReachTask.surface_samples``), at the cost of only what is near. Each link's samples and spheres
move rigidly together: each sample is grouped with the link sphere (c, r) it is deepest in (or least outside), and
the group's ``excess`` (how far its samples reach out of that sphere, < 0 when all are inside) is a constant. Signed
distances to exact shapes are 1-Lipschitz, so every sample p of the group has d(p) >= d(c) - r - excess: the
sphere's gap minus the excess. Only the (row, group) pairs whose bound is below ``near`` are evaluated sample by
sample; the result equals the evaluation of every sample wherever that is below ``near`` (tested against it).

What samples cannot see: an obstacle's corner or edge poking into a link's surface between samples, less deeply than
about their spacing (5 mm); the spheres' clearance, which the envs measure, still bounds that.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import Tensor

from torchfabrics import tree

from .scene import gaps, smallest, smallest_per_point

NEAR = 0.05  # m: (row, sample group) pairs whose bound is below this are evaluated sample by sample


@dataclass(frozen=True)
class LinkSurfaces:
    """Surface samples of a robot's links, grouped by the link sphere that holds them best: group g has samples
    ``points[g]`` (P_g, 3) in joint frame ``frames[g]`` (0: the base, which no joint moves: left out against static
    sets, as the fabric's base spheres are), its sphere ``spheres[g]`` and ``excess[g]`` (m): the largest distance of
    a sample outside that sphere (negative: every sample is inside by at least that much). A link no sphere is on
    is one group with sphere -1: nothing bounds it, so it is evaluated every time."""

    frames: tuple[int, ...]
    points: tuple[Tensor, ...]
    spheres: tuple[int, ...]
    excess: tuple[float, ...]

    @classmethod
    def of(cls, task) -> LinkSurfaces:
        """The surfaces of a ``RobotReachTask``'s robot (``task.surface_samples()``), grouped by its link spheres."""
        chain, spheres = task.robot.chain, task.robot.spheres
        centers, radii = spheres.centers.to(task.dtype), task.sphere_radii.cpu().to(task.dtype)
        frames, points, owners, excess = [], [], [], []
        for link, samples in task.surface_samples().items():
            index = torch.tensor([i for i, name in enumerate(spheres.links) if name == link], dtype=torch.int64)
            frame, T = chain.locate(link)
            samples, T = torch.as_tensor(samples, dtype=task.dtype), T.to(task.dtype)
            joint = (samples @ T[:3, :3].T + T[:3, 3]).to(task.device)  # in the joint frame
            if not len(index):  # no sphere holds this link's samples: all of them are evaluated every time
                frames.append(frame)
                points.append(joint)
                owners.append(-1)
                excess.append(math.inf)
                continue
            outside, owner = (torch.cdist(samples, centers[index]) - radii[index]).min(-1)  # (P,) in the link frame
            for k in torch.unique(owner).tolist():
                mine = owner == k
                frames.append(frame)
                points.append(joint[mine.to(task.device)])
                owners.append(int(index[k]))
                excess.append(float(outside[mine].max()))
        return cls(tuple(frames), tuple(points), tuple(owners), tuple(excess))

    def clearance(self, task, sets: tuple, q: Tensor, near: float = NEAR, every: bool = False) -> Tensor:
        """The smallest signed distance (B,) (m) of the surface samples at q (B, n) to the obstacle ``sets`` (their
        exact shapes): exact (to the samples) where it is below ``near``, a lower bound of at least ``near``
        elsewhere; ``every=True`` evaluates every sample (the reference the pruning is tested against)."""
        points, kw = task.body_points(q), {"dtype": q.dtype, "device": q.device}
        owner = torch.tensor(self.spheres, device=q.device)
        excess, base = torch.tensor(self.excess, **kw), torch.tensor(self.frames, device=q.device) == 0
        out, frames = torch.full_like(q[:, 0], torch.inf), None
        for s in sets:  # one set at a time: a table near every row need not drag the shelf's boxes along
            against = (s,)
            sphere = smallest_per_point(gaps(against, points, task.sphere_radii, task.fixed_points()))  # (B, S)
            bound = torch.where(owner >= 0, sphere[:, owner.clamp(min=0)] - excess, -torch.inf)  # (B, G): no sample
            if not s.moving:  # of group g is nearer; the base stands in the static sets it cannot leave
                bound = torch.where(base, torch.inf, bound)
            empty = ~s.active.any(-1, keepdim=True)  # (B, 1): rows without an obstacle in this set
            bound = torch.where(empty, torch.inf, bound)
            if not every:
                out = torch.minimum(out, bound.clamp(min=near).amin(-1))
            pairs = (bound < torch.inf) if every else bound < near  # (B, G): evaluated sample by sample
            for g in torch.nonzero(pairs.any(0)).flatten().tolist():
                rows = torch.nonzero(pairs[:, g]).flatten()
                frames = task.robot.chain.frames(q) if frames is None else frames  # (B, n + 1, 4, 4)
                F = frames[rows, self.frames[g]]  # (R, 4, 4)
                world = self.points[g] @ F[:, :3, :3].transpose(1, 2) + F[:, None, :3, 3]  # (R, P_g, 3)
                d = smallest(gaps(tree.take(against, rows, q.shape[0]), world))
                out[rows] = torch.minimum(out[rows], d)
        return out
