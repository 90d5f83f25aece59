"""A figure of a robot's collision spheres over its links, to check a fit by eye.

``draw_spheres(ax, robot, q)`` draws on 3-D matplotlib axes: each link's spheres in the link's color, the link
geometry's surface as dots of the same color (``robot.geometry``: where a dot shows outside its spheres, the fit
misses it) and the chain's joint origins and TCP as a line. ``spheres_figure(robot, q, path)`` is a two-view Figure
(written as PNG at ``path``); ``python -m torchfabrics.robots.urdf_spheres ... --figure spheres.png`` writes one
after a fit.
"""

from __future__ import annotations

import numpy as np
import torch
from matplotlib.figure import Figure

from .robot import Robot

COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown", "tab:pink", "tab:olive",
          "tab:cyan", "tab:gray")  # fmt: skip
DOTS = 400  # surface samples drawn per link


def unit_sphere(meridians: int, parallels: int) -> np.ndarray:
    """Points (3, parallels, meridians) on the unit sphere, a grid for ``plot_surface(*(center + r * grid))``."""
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, meridians), np.linspace(0, np.pi, parallels))
    return np.stack([np.cos(u) * np.sin(v), np.sin(u) * np.sin(v), np.cos(v)])


def _configuration(robot: Robot, q) -> torch.Tensor:
    q = robot.ready if q is None else torch.as_tensor(q, dtype=torch.float64).flatten()
    if q.shape != (robot.n,):
        raise ValueError(f"q must hold {robot.n} joint values (one per joint of {robot.name!r}); got {tuple(q.shape)}")
    return q[None]


def draw_spheres(ax, robot: Robot, q=None, surface: bool = True, alpha: float = 0.3) -> None:
    """Draw ``robot``'s collision spheres at the configuration ``q`` (n,) (default: ``robot.ready``) on the 3-D
    axes ``ax``; ``surface``: also the link geometry's surface samples (if the robot has geometry)."""
    s = robot.spheres
    if s is None:
        raise ValueError(f"robot {robot.name!r} has no collision spheres (fit_collision_spheres, or spheres=)")
    q = _configuration(robot, q)
    centers = robot.collision_points()(q).view(-1, 3).numpy()
    unit = unit_sphere(13, 7)
    links = list(dict.fromkeys(s.links))
    color = {link: COLORS[k % len(COLORS)] for k, link in enumerate(links)}
    for c, r, link in zip(centers, s.radii.tolist(), s.links, strict=True):
        ax.plot_surface(*(c[:, None, None] + r * unit), color=color[link], alpha=alpha, linewidth=0, shade=True)
    if surface and robot.geometry:
        from .collision import surface_samples  # the meshes' samples (needs the mesh extra for mesh files)

        for link, (points, _) in surface_samples(robot, DOTS, seed=11).items():
            world = robot.points([link] * len(points), points)(q).view(-1, 3).numpy()
            ax.scatter(*world.T, s=1, color=color.get(link, "black"), depthshade=False)
    joints = torch.cat([robot.chain.frames(q)[0, :, :3, 3], robot.end_effector()(q).view(1, 3)]).numpy()
    ax.plot(*joints.T, "-o", color="black", lw=1.5, markersize=3)
    lo, hi = (centers - s.radii.numpy()[:, None]).min(0), (centers + s.radii.numpy()[:, None]).max(0)
    ax.set(xlim=(lo[0], hi[0]), ylim=(lo[1], hi[1]), zlim=(lo[2], hi[2]), xlabel="x (m)", ylabel="y (m)")
    ax.set_box_aspect(tuple(hi - lo))


def spheres_figure(robot: Robot, q=None, path=None, views=((20, -60), (20, 30))) -> Figure:
    """A Figure of ``robot``'s spheres at ``q`` (default: ready) from ``views`` ((elevation, azimuth) degrees),
    saved as PNG at ``path`` if given."""
    fig = Figure(figsize=(4.5 * len(views), 4.8), dpi=100)
    for k, (elev, azim) in enumerate(views):
        ax = fig.add_subplot(1, len(views), k + 1, projection="3d", elev=elev, azim=azim)
        draw_spheres(ax, robot, q)
    count, links = len(robot.spheres.radii), len(set(robot.spheres.links))
    dots = ", link surfaces as dots" if robot.geometry else ""
    fig.suptitle(f"{robot.name}: {count} collision spheres on {links} links{dots}")
    fig.tight_layout()
    if path is not None:
        fig.savefig(path)
    return fig
