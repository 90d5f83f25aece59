"""``rgb_array`` frames of fabric scenes with matplotlib (Agg canvas, no pyplot state): 2-D scenes (the robot's
polyline, limits, floor) and 3-D scenes (the arm's joint origins and TCP, its collision spheres), with every obstacle
kind of the scene's sets drawn: spheres / circles, capsules, boxes, planes (their obstacle side within the workspace
box) and points; sensed sets (a depth camera's points) as dots over the true shapes.

``examples/env_traps.py`` draws the README's figures with ``draw_scene`` / ``draw_scene_3d``.
"""

from __future__ import annotations

import itertools

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Polygon, Rectangle

from torchfabrics.components import Boxes, Capsules, Planes, Points, Spheres
from torchfabrics.robots.figure import unit_sphere

SIZE_PX, DPI = 400, 100
GRAY, CLOUD = "tab:gray", "tab:orange"


def draw_scene(ax, task, state, index: int, trails=()) -> None:
    """Draw sub-env ``index`` of a 2-D task (obstacles, goal, limits/floor, robot) on ``ax``; ``trails``:
    (points (T, 2), color, label) paths to overlay."""
    lo, hi = task.workspace_lo.cpu().numpy(), task.workspace_hi.cpu().numpy()
    scene = state.scene
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.axis("off")
    for kind, obstacle, sensed in _active_obstacles(task, scene, index):
        _draw_2d(ax, kind, obstacle, lo, hi, sensed)
    for kind, value in task.render_boundaries():
        if kind == "box":  # coordinate limits ((x0, y0), (x1, y1))
            (x0, y0), (x1, y1) = value
            ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, edgecolor="black", lw=1.5))
        elif kind == "floor":  # floor height
            ax.axhspan(lo[1], value, color="saddlebrown", alpha=0.4)
    for points, color, label in trails:
        ax.plot(points[:, 0], points[:, 1], "-", color=color, lw=2, label=label)
    goal = scene.goal[index].cpu().numpy()
    ax.plot(goal[0], goal[1], marker="*", color="tab:green", markersize=16)
    body = task.skeleton(state.q[index : index + 1])[0].detach().cpu().numpy()  # (J, 2)
    ax.plot(body[:, 0], body[:, 1], "-o", color="tab:blue", lw=3, markersize=6)
    if trails:
        ax.legend(loc="upper left", fontsize=8)


def draw_scene_3d(ax, task, state, index: int, trails=()) -> None:
    """Draw sub-env ``index`` of a 3-D task on the 3-D axes ``ax``: obstacles, goal, the arm's joints and TCP;
    ``trails``: (points (T, 3), color, label) paths to overlay."""
    lo, hi = task.workspace_lo.cpu().numpy(), task.workspace_hi.cpu().numpy()
    scene = state.scene
    for kind, obstacle, sensed in _active_obstacles(task, scene, index):
        _draw_3d(ax, kind, obstacle, lo, hi, sensed)
    for points, color, label in trails:
        ax.plot(*points.T, "-", color=color, lw=2, label=label)
    ax.scatter(*scene.goal[index].cpu().numpy(), marker="*", s=200, color="tab:green")
    arm = task.skeleton(state.q[index : index + 1])[0].detach().cpu().numpy()  # (J, 3)
    ax.plot(*arm.T, "-o", color="tab:blue", lw=3, markersize=4)
    radii = task.point_radii()
    if radii is not None:  # the body's collision spheres
        unit = unit_sphere(9, 5)
        body = task.body_points(state.q[index : index + 1])[0].detach().cpu().numpy()  # (P, 3)
        for c, r in zip(body, radii.detach().cpu().numpy().reshape(-1), strict=True):
            ax.plot_surface(*(c[:, None, None] + r * unit), color="tab:blue", alpha=0.15, linewidth=0)
    ax.set(
        xlim=(lo[0], hi[0]), ylim=(lo[1], hi[1]), zlim=(lo[2], hi[2]), xticklabels=[], yticklabels=[], zticklabels=[]
    )
    ax.set_box_aspect(tuple(hi - lo), zoom=1.3)
    ax.view_init(elev=20, azim=-35)
    if trails:
        ax.legend(loc="upper left", fontsize=8)


def render_scene(task, state, index: int) -> np.ndarray:
    """A (SIZE_PX, SIZE_PX, 3) uint8 frame of sub-env ``index`` (3-D axes for a task with ``dim`` 3)."""
    fig = Figure(figsize=(SIZE_PX / DPI, SIZE_PX / DPI), dpi=DPI)
    canvas = FigureCanvasAgg(fig)
    if task.dim == 3:
        draw_scene_3d(fig.add_axes((0, 0, 1, 1), projection="3d"), task, state, index)
    else:
        draw_scene(fig.add_axes((0, 0, 1, 1)), task, state, index)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()


def _active_obstacles(task, scene, index: int):
    """(kind, fields as numpy, sensed) of every active obstacle of sub-env ``index``, set by set in layout order."""
    out = []
    for group, s in zip(task.layout, scene.obstacles, strict=True):
        active = s.active[index].cpu().numpy()
        fields = {name: getattr(s, name) for name in s.per_obstacle if getattr(s, name) is not None}
        fields["sizes"] = s.sizes
        rows = {name: t[index].detach().cpu().numpy() for name, t in fields.items()}
        for k in np.flatnonzero(active):
            out.append((type(s), {name: v[k] for name, v in rows.items()}, group.role == "sensed"))
    return out


def _box_corners(o: dict) -> np.ndarray:
    """The 2^d corners (2^d, d) of a box (center, half extents, rotation)."""
    c, h = o["centers"], o["half_extents"]
    R = o.get("rotations", np.eye(len(c)))
    signs = np.array(list(itertools.product([-1.0, 1.0], repeat=len(c))))
    return c + (signs * h) @ R.T


def _plane_polygon_2d(o: dict, lo: np.ndarray, hi: np.ndarray) -> np.ndarray | None:
    """The part (V, 2) of the workspace rectangle on a 2-D plane's obstacle side (n . x < offset)."""
    corners = np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]])
    return _clip(corners, o["normals"], o["offsets"])


def _clip(polygon: np.ndarray, n: np.ndarray, offset: float) -> np.ndarray | None:
    """The convex ``polygon`` (V, 2) clipped to n . x <= offset (Sutherland-Hodgman), None if empty."""
    out = []
    for a, b in zip(polygon, np.roll(polygon, -1, 0), strict=True):
        fa, fb = a @ n - offset, b @ n - offset
        if fa <= 0:
            out.append(a)
        if fa * fb < 0:
            out.append(a + (b - a) * fa / (fa - fb))
    return np.array(out) if len(out) >= 3 else None


def _draw_2d(ax, kind, o: dict, lo, hi, sensed: bool) -> None:
    if kind is Spheres:
        ax.add_patch(Circle(o["centers"], o["radii"], color=GRAY, alpha=0.8))
    elif kind is Points:
        r = max(float(o["sizes"]), 0.0)
        if r > 0:
            ax.add_patch(Circle(o["points"], r, color=CLOUD if sensed else GRAY, alpha=0.6))
        ax.plot(*o["points"], ".", color=CLOUD if sensed else "black", markersize=3)
    elif kind is Capsules:
        a, b, r = o["starts"], o["ends"], float(o["radii"])
        d = b - a
        normal = np.array([-d[1], d[0]]) / max(np.linalg.norm(d), 1e-12) * r
        ax.add_patch(Polygon([a + normal, b + normal, b - normal, a - normal], color=GRAY, alpha=0.8))
        for end in (a, b):
            ax.add_patch(Circle(end, r, color=GRAY, alpha=0.8))
    elif kind is Boxes:
        corners = _box_corners(o)[[0, 1, 3, 2]]  # around the rectangle
        ax.add_patch(Polygon(corners, color=GRAY, alpha=0.8))
    elif kind is Planes:
        polygon = _plane_polygon_2d(o, lo, hi)
        if polygon is not None:
            ax.add_patch(Polygon(polygon, color="saddlebrown", alpha=0.4))


def _draw_3d(ax, kind, o: dict, lo, hi, sensed: bool) -> None:
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    unit = unit_sphere(16, 9)
    if kind is Spheres:
        ax.plot_surface(*(o["centers"][:, None, None] + o["radii"] * unit), color=GRAY, alpha=0.5, linewidth=0)
    elif kind is Points:
        ax.scatter(*o["points"], s=4, color=CLOUD if sensed else "black")
    elif kind is Capsules:
        a, b, r = o["starts"], o["ends"], float(o["radii"])
        t = np.linspace(0, 1, 8)[:, None]
        for p in a + t * (b - a):  # spheres along the segment: the capsule's hull, roughly
            ax.plot_surface(*(p[:, None, None] + r * unit), color=GRAY, alpha=0.25, linewidth=0)
    elif kind is Boxes:
        corners = _box_corners(o)  # (8, 3), corner i has bit j set where axis j is +
        faces = []
        for axis in range(3):
            for side in (0, 1):
                idx = [i for i in range(8) if (i >> (2 - axis)) & 1 == side]
                face = corners[idx]
                faces.append(face[[0, 1, 3, 2]])
        ax.add_collection3d(Poly3DCollection(faces, facecolor=GRAY, alpha=0.35, edgecolor="dimgray", lw=0.3))
    elif kind is Planes:
        polygon = _plane_polygon_3d(o["normals"], float(o["offsets"]), lo, hi)
        if polygon is not None:
            ax.add_collection3d(Poly3DCollection([polygon], facecolor="saddlebrown", alpha=0.3))


def _plane_polygon_3d(n: np.ndarray, offset: float, lo: np.ndarray, hi: np.ndarray) -> np.ndarray | None:
    """The plane n . x = offset within the workspace box: its intersection with the box's 12 edges, ordered around
    their centroid (V, 3); None if it misses the box."""
    corners = np.array(list(itertools.product(*zip(lo, hi, strict=True))))  # (8, 3)
    points = []
    for i, j in itertools.combinations(range(8), 2):
        a, b = corners[i], corners[j]
        if np.count_nonzero(a != b) != 1:
            continue  # not an edge
        fa, fb = a @ n - offset, b @ n - offset
        if fa * fb <= 0 and fa != fb:
            points.append(a + (b - a) * fa / (fa - fb))
    if len(points) < 3:
        return None
    points = np.array(points)
    center = points.mean(0)
    e1 = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    angle = np.arctan2((points - center) @ e2, (points - center) @ e1)
    return points[np.argsort(angle)]
