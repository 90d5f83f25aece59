"""Collision spheres fitted to link surfaces, and the self-collision link pairs that go with them.

``read_obj`` reads a triangle mesh, ``sample_surface`` draws area-weighted points with outward normals on it
(``winding_number`` tells inside from outside), ``fit_spheres`` covers such samples with few spheres,
``grow_to_cover`` grows their radii over more samples, ``self_collision_pairs`` picks the link pairs a
self-collision barrier should keep apart and ``spheres_yaml`` writes the YAML that ``load_spheres`` reads.
``save_samples`` / ``load_samples`` keep per-link samples in an ``.npz`` file. Nothing here is robot specific
(``panda_assets`` builds the Panda's files with it, ``collision`` any URDF robot's).

The fit (``fit_spheres``), for samples p_i with outward unit normals n_i:

1. Medial candidates, by the shrinking-ball algorithm (Ma, Bae, Choi, Yoon: "3D medial axis point approximation
   using nearest neighbors and the normal field", 2012): for each p_i the largest ball that touches p_i, has
   its center on the inward ray p_i - rho n_i and holds no other sample. Its center approximates a point of the
   medial axis and the ball lies inside the body (up to the sample spacing).
2. Each candidate is grown by ``margin``: every point of B(c, rho + margin) is within ``margin`` of the inscribed
   ball B(c, rho), so no sphere reaches more than ``margin`` past the body.
3. Set cover: greedily take the grown candidate that covers the most samples not yet covered, until every sample
   is covered (each sample's own candidate covers it, so this ends); then a local search drops a redundant
   sphere or exchanges two spheres for one, or three for two (a sphere and two of its 6 nearest, any three on a
   link of up to 7), while any such move exists (on the Panda's links this reaches 32 spheres where greedy alone
   takes 42 and the exact set cover of the same candidates 30). Its time is bounded whatever the link's size or
   flatness: pairs are any two on a link of up to 40 spheres (``ALL_PAIRS``), else a sphere and one of its 6
   nearest, and a greedy cover of more than 200 spheres (``EXCHANGE_LIMIT``) is kept as it is (a 1 m cube or a
   1 m x 1 m plate at the default 2,000 samples and 3 cm margin: 130 spheres in 10-16 s, where the all-pairs
   search took minutes).
4. Tighten: assign each sample to the chosen sphere it lies deepest in and shrink every radius to its farthest
   assigned sample, until nothing changes (radii never grow).

5. Grow every radius by ``COVER_SLACK`` = 64 ulps of the samples' extent (max |p|, float64): r above is a max of
   distances computed one way, and another formula for |p - c| (``torch.cdist``'s matrix form, a norm) rounds
   differently by a few ulps; the slack is what makes "inside" hold whichever way it is computed.

So every sample lies in some sphere, |p - c| <= r - COVER_SLACK (to rounding), and ``margin`` trades
the count for how far the spheres bulge past the surface (larger margin: fewer, fatter spheres). Costs O(N^2)
time and memory in the N samples of a link (3000: about a second per link on one CPU thread).
"""

from __future__ import annotations

import itertools
import json
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import torch
import yaml
from torch import Tensor
from tqdm import tqdm

from .chain import KinematicChain


def read_obj(path) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (V, 3) float64 and triangles (F, 3) int64 of a Wavefront OBJ file (polygons fanned into
    triangles; texture, normal, line and material records are ignored)."""
    vertices, faces = [], []
    for line in Path(path).read_text().splitlines():
        tokens = line.split()
        if not tokens:
            continue
        if tokens[0] == "v":
            vertices.append([float(v) for v in tokens[1:4]])
        elif tokens[0] == "f":
            index = [int(t.split("/")[0]) for t in tokens[1:]]
            index = [i - 1 if i > 0 else len(vertices) + i for i in index]  # 1-based, negative = relative
            faces += [[index[0], index[k], index[k + 1]] for k in range(1, len(index) - 1)]
    return np.asarray(vertices, dtype=np.float64).reshape(-1, 3), np.asarray(faces, dtype=np.int64).reshape(-1, 3)


def transform_mesh(vertices: np.ndarray, T) -> np.ndarray:
    """Vertices (V, 3) moved by the (4, 4) transform ``T``."""
    T = np.asarray(T, dtype=np.float64)
    return vertices @ T[:3, :3].T + T[:3, 3]


def mesh_area(vertices, faces) -> float:
    """The surface area of a triangle mesh."""
    tri = np.asarray(vertices, dtype=np.float64)[np.asarray(faces)]  # (F, 3, 3)
    return float(0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=-1).sum())


def sample_surface(vertices, faces, count: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """``count`` points (count, 3) drawn uniformly by area on the triangles and their outward unit normals
    (count, 3) (the faces' winding: counter-clockwise seen from outside). float64."""
    tri = np.asarray(vertices, dtype=np.float64)[np.asarray(faces)]  # (F, 3, 3)
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area = np.linalg.norm(cross, axis=-1)
    keep = area > 0
    tri, cross, area = tri[keep], cross[keep], area[keep]
    rng = np.random.default_rng(seed)
    face = rng.choice(len(tri), size=count, p=area / area.sum())
    u, v = rng.random(count), rng.random(count)
    flip = u + v > 1  # fold the unit square onto the triangle
    u, v = np.where(flip, 1 - u, u), np.where(flip, 1 - v, v)
    t = tri[face]
    points = t[:, 0] + u[:, None] * (t[:, 1] - t[:, 0]) + v[:, None] * (t[:, 2] - t[:, 0])
    return points, cross[face] / area[face, None]


def winding_number(vertices, faces, points, chunk: int = 1024) -> np.ndarray:
    """The winding number (P,) of a closed, outward-wound triangle mesh around ``points`` (P, 3): ~1 inside,
    ~0 outside (the solid angles of the triangles, Van Oosterom & Strackee 1983)."""
    tri = np.asarray(vertices, dtype=np.float64)[np.asarray(faces)]  # (F, 3, 3)
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    out = np.empty(len(points))
    for s in range(0, len(points), chunk):
        r = tri[None] - points[s : s + chunk, None, None]  # (p, F, 3, 3)
        a, b, c = r[:, :, 0], r[:, :, 1], r[:, :, 2]
        la, lb, lc = (np.linalg.norm(x, axis=-1) for x in (a, b, c))
        det = (a * np.cross(b, c)).sum(-1)
        dot = lambda x, y: (x * y).sum(-1)  # noqa: E731
        denominator = la * lb * lc + dot(a, b) * lc + dot(a, c) * lb + dot(b, c) * la
        out[s : s + chunk] = 2 * np.arctan2(det, denominator).sum(-1) / (4 * math.pi)
    return out


def _as_tensor(x) -> Tensor:
    return torch.as_tensor(np.asarray(x), dtype=torch.float64)


COVER_ULPS = 64  # the fitted radii's slack, in ulps of the samples' extent (see the module docstring, step 5)


def cover_slack(points) -> float:
    """``COVER_ULPS`` ulps (float64) of the extent max |p| of ``points`` (N, 3) (m): the slack ``fit_spheres`` and
    ``grow_to_cover`` add to the radii, so that "inside" does not depend on how a distance is rounded."""
    return COVER_ULPS * torch.finfo(torch.float64).eps * float(_as_tensor(points).norm(dim=-1).max())


def medial_balls(points, normals, chunk: int = 2048) -> tuple[Tensor, Tensor]:
    """The shrinking-ball medial candidates of samples (N, 3) with outward normals (N, 3): centers (N, 3) and
    radii (N,) of the largest ball that touches each sample from inside and holds no other sample. In closed
    form: sample j lies inside the ball of radius r at p_i + r m_i (m_i = -n_i) iff |d|^2 < 2 r m_i.d
    (d = p_j - p_i), so the radius is min |d|^2 / (2 m_i.d) over the samples with m_i.d > 0."""
    p, m = _as_tensor(points), -torch.nn.functional.normalize(_as_tensor(normals), dim=-1)  # m: inward
    r = torch.empty(p.shape[0], dtype=torch.float64)
    for s in range(0, p.shape[0], chunk):
        ps, ms = p[s : s + chunk], m[s : s + chunk]
        along = ms @ p.mT - (ms * ps).sum(-1, keepdim=True)  # (k, N): m_i.(p_j - p_i)
        radius = torch.cdist(ps, p).square() / (2 * along)
        r[s : s + chunk] = torch.where(along > 0, radius, float("inf")).amin(-1)
    r = torch.where(torch.isfinite(r), r, 0.0)  # a sample with no other sample ahead of it (e.g. a lone one)
    return p + r[:, None] * m, r


def _exchange(cover: Tensor, chosen: list[int], centers: Tensor, top: int = 400) -> list[int]:
    """Local search on a set cover (``cover`` (candidates, samples) bool, ``chosen`` candidate indices, the
    candidates' ``centers`` (candidates, 3)): drop a redundant candidate, or replace two chosen candidates by one,
    or three by two, that cover what the rest leaves uncovered, until no such move is left (three-for-two tries
    triples of a chosen candidate and two of its ``NEAR`` nearest, all triples when there are few, and searches
    the ``top`` candidates that cover the most of it)."""
    if len(chosen) > EXCHANGE_LIMIT:  # the greedy cover stands: the fit's time stays bounded however large the link
        return chosen
    while (better := _move(cover, chosen, centers, top)) is not None:
        chosen = better
    return chosen


NEAR = 6  # three-for-two moves: a chosen sphere with two of its 6 nearest chosen ones
EXCHANGE_LIMIT = 200  # greedy covers of more spheres are kept as they are (no local search)
ALL_PAIRS = 40  # two-for-one moves try every pair up to this many spheres, beyond it each with its NEAR nearest


def _groups(chosen: list[int], size: int, centers: Tensor):
    """The groups of ``size`` chosen candidates a move tries: all of them while few, else each chosen candidate with
    (one or two of) its ``NEAR`` nearest, so that a move costs O(S NEAR^2 N) however large the link (its time
    bounded)."""
    if size == 1 or len(chosen) <= (ALL_PAIRS if size == 2 else NEAR + 1):
        return itertools.combinations(chosen, size)
    d = torch.cdist(centers[chosen], centers[chosen]).fill_diagonal_(math.inf)
    near = d.argsort(-1)[:, :NEAR].tolist()
    groups = {tuple(sorted((a, *r))) for a in range(len(chosen)) for r in itertools.combinations(near[a], size - 1)}
    return [tuple(chosen[i] for i in group) for group in sorted(groups)]


def _move(cover: Tensor, chosen: list[int], centers: Tensor, top: int) -> list[int] | None:
    count = cover[chosen].sum(0)  # (samples,): how many chosen candidates cover each
    for size in (1, 2, 3):
        for group in _groups(chosen, size, centers):
            rest = [k for k in chosen if k not in group]
            need = count == cover[list(group)].sum(0)  # what only the group covers
            if size == 1 and not bool(need.any()):
                return rest
            hit = cover[:, need].float()  # (candidates, U)
            if size == 2 and bool((ok := hit.sum(-1) == need.sum()).any()):
                return [*rest, int(torch.where(ok, cover.sum(-1), -1).argmax())]  # the one covering the most
            if size == 3:
                best = torch.argsort(hit.sum(-1), descending=True)[:top]
                miss = 1 - hit[best]
                pair = torch.nonzero(miss @ miss.mT == 0)  # two candidates that miss nothing together
                if len(pair):
                    return [*rest, *best[pair[0]].tolist()]
    return None


def fit_spheres(points, normals, margin: float = 0.02, pad: float = 0.0) -> tuple[Tensor, Tensor]:
    """Few spheres that cover the surface samples ``points`` (N, 3) with outward ``normals`` (N, 3): centers
    (S, 3) and radii (S,), float64, every sample inside some sphere (see the module docstring). ``margin`` (m):
    how far a sphere may reach past the body (a candidate's inscribed radius plus ``margin``); ``pad`` (m): added
    to the final radii (covering the surface between the samples). Spheres come in the order they were chosen."""
    if not margin > 0 or not pad >= 0:
        raise ValueError(f"margin must be > 0 and pad >= 0; got {margin}, {pad}")
    p = _as_tensor(points)
    if p.ndim != 2 or p.shape[1] != 3 or p.shape[0] == 0 or _as_tensor(normals).shape != p.shape:
        raise ValueError(f"points and normals must have the same shape (N, 3), N >= 1; got {tuple(p.shape)}")
    centers, rho = medial_balls(p, normals)
    cover = torch.cdist(centers, p) <= (rho + margin)[:, None]  # (N candidates, N samples)
    counts, uncovered, chosen = cover.float(), torch.ones(p.shape[0]), []
    while bool(uncovered.any()):
        best = int((counts @ uncovered).argmax())  # the candidate covering the most uncovered samples
        chosen.append(best)
        uncovered[cover[best]] = 0
    chosen = _exchange(cover, chosen, centers)
    c, r = centers[chosen], (rho + margin)[chosen]
    d = torch.cdist(c, p)  # (S, N)
    for _ in range(100):  # tighten: each sample to the sphere it lies deepest in, radii to the farthest one
        owner = (d - r[:, None]).argmin(0)  # (N,)
        new = torch.zeros_like(r).scatter_reduce(0, owner, d[owner, torch.arange(p.shape[0])], "amax")
        if bool(torch.equal(new, r)):
            break
        r = new
    keep = torch.zeros_like(r, dtype=torch.bool)
    keep[owner] = True  # drop a sphere that lost all its samples to the others
    return c[keep], r[keep] + cover_slack(p) + pad


def grow_to_cover(centers, radii, points) -> Tensor:
    """``radii`` (S,) grown so that every point (P, 3) is inside a sphere by ``cover_slack``: a point that is not
    grows the one it is least outside of (for surface points between the fitted samples). float64."""
    c, r, p = _as_tensor(centers), _as_tensor(radii), _as_tensor(points)
    d = torch.cdist(p, c)  # (P, S)
    owner = (d - r).argmin(-1)
    reach = d[torch.arange(len(p)), owner] + cover_slack(p)
    return r.scatter_reduce(0, owner, reach, "amax")


def fit_link_spheres(
    samples: Mapping, margin: float | Mapping[str, float] = 0.02, pad: float = 0.0, progress: bool = False
) -> dict[str, tuple[Tensor, Tensor]]:
    """``fit_spheres`` per link: ``samples`` link name -> (points (N, 3), normals (N, 3)); ``margin``: one for all
    links or link name -> margin; ``progress``: a bar over the links on a terminal (tqdm). Returns link name ->
    (centers (S, 3), radii (S,))."""
    margins = margin if isinstance(margin, Mapping) else dict.fromkeys(samples, margin)
    bar = tqdm(samples.items(), desc="fitting spheres", unit="link", disable=None if progress else True)
    return {link: fit_spheres(points, normals, margins[link], pad) for link, (points, normals) in bar}


def sphere_gaps_at(chain: KinematicChain, spheres: Mapping, q: Tensor) -> tuple[list[str], Tensor, Tensor]:
    """Link names (S,) of all spheres, their surface gaps (B, S, S) at configurations ``q`` (B, n) and their
    summed radii (S, S)."""
    links = [link for link, (c, _) in spheres.items() for _ in range(len(c))]
    centers = torch.cat([_as_tensor(c) for c, _ in spheres.values()])
    radii = torch.cat([_as_tensor(r) for _, r in spheres.values()])
    world = chain.points(links, centers)(q).view(q.shape[0], -1, 3)
    summed = radii[:, None] + radii[None]
    return links, torch.cdist(world, world) - summed, summed


def self_collision_pairs(
    chain: KinematicChain,
    spheres: Mapping,
    ready,
    samples: int = 5000,
    clearance: float = 0.5,
    reach: float = 0.02,
    seed: int = 0,
) -> list[tuple[str, str]]:
    """The link pairs a self-collision barrier should keep apart: links two or more joint frames apart (closer
    ones cannot separate) whose spheres come within ``reach`` (m) of each other at one of ``samples`` uniform
    random configurations within the limits (continuous joints: a full turn about ``ready``; a pair that never
    gets near needs no barrier), but are more than ``clearance`` times their summed radii apart at ``ready`` (n,)
    (the self-collision distance x = |c_a - c_b| / (r_a + r_b) - 1 > clearance: a pair that is close at the ready
    pose would push the arm away from it). ``spheres``: link name -> (centers, radii) (in the link frames). Pairs
    (later link, earlier link) in chain order."""
    names = list(spheres)
    frame = {link: chain.locate(link)[0] for link in names}
    names.sort(key=lambda link: frame[link])
    ready = _as_tensor(ready).view(-1)
    lower = torch.where(torch.isfinite(chain.lower), chain.lower, ready - math.pi)  # continuous: a full turn
    upper = torch.where(torch.isfinite(chain.upper), chain.upper, ready + math.pi)
    g = torch.Generator().manual_seed(seed)
    q = lower + (upper - lower) * torch.rand(samples, chain.n, generator=g, dtype=torch.float64)
    links, gap, summed = sphere_gaps_at(chain, spheres, torch.cat([ready[None], q]))
    index = {link: torch.tensor([i for i, name in enumerate(links) if name == link]) for link in names}
    pairs = []
    for b, later in enumerate(names):
        for earlier in names[:b]:
            if frame[later] - frame[earlier] < 2:
                continue
            block = gap[:, index[later]][:, :, index[earlier]]  # (1 + samples, S_a, S_b)
            x = block[0] / summed[index[later]][:, index[earlier]]
            if float(x.min()) > clearance and float(block[1:].min()) < reach:
                pairs.append((later, earlier))
    return pairs


def spheres_yaml(
    spheres: Mapping,
    pairs,
    header: str = "",
    comments: Mapping | None = None,
    digits: int = 4,
    joints: Sequence[str] | None = None,
) -> str:
    """The ``load_spheres`` YAML text of ``spheres`` (link name -> (centers, radii)) and ``pairs`` (link pairs);
    ``header``: comment lines on top, ``comments``: an optional comment per link, ``joints``: the movable joints of
    the chain they were fitted on (``load_spheres`` refuses them on another). Centers are rounded to ``digits``
    decimals and radii rounded up, so the written spheres still contain the fitted ones."""
    scale = 10**digits
    lines = [f"# {line}".rstrip() for line in header.splitlines()]
    if joints is not None:
        lines.append("chain_joints: [" + ", ".join(_name(j) for j in joints) + "]  # the chain fitted on, base to tip")
    lines.append("spheres:            # link name: list of [x, y, z, radius] in the link frame (m)")
    for link, (centers, radii) in spheres.items():
        note = (comments or {}).get(link)
        lines.append(f"  {_name(link)}:" + (f"  # {note}" if note else ""))
        for center, radius in zip(_as_tensor(centers).tolist(), _as_tensor(radii).tolist(), strict=True):
            rounded = [round(v, digits) + 0.0 for v in center]  # + 0.0: no "-0.0000"
            shift = math.dist(rounded, center)  # rounding the center moves it: grow the radius by as much
            r = math.ceil((radius + shift) * scale - 1e-9) / scale
            lines.append("    - [" + ", ".join(f"{v:.{digits}f}" for v in [*rounded, r]) + "]")
    lines.append("self_collision:     # link pairs (two or more joints apart) whose spheres must stay apart")
    lines += [f"  - [{_name(a)}, {_name(b)}]" for a, b in pairs]
    return "\n".join(lines) + "\n"


def _name(link: str) -> str:
    """A link name as YAML: plain where it reads back as itself in a key and in a flow list, else quoted."""
    try:
        plain = yaml.safe_load(f"{link}: [{link}]") == {link: [link]}
    except yaml.YAMLError:
        plain = False
    return link if plain else json.dumps(link)


def save_samples(path, samples: Mapping) -> None:
    """Write per-link surface samples (link name -> (points (N, 3), normals (N, 3))) to an ``.npz`` file:
    ``<link>.points`` float32 (m, in the link frame) and ``<link>.normals`` float16 (outward unit normals)."""
    arrays = {}
    for link, (points, normals) in samples.items():
        normals = np.asarray(normals, dtype=np.float64)
        normals = normals / np.linalg.norm(normals, axis=-1, keepdims=True)
        arrays[f"{link}.points"] = np.asarray(points, dtype=np.float32)
        arrays[f"{link}.normals"] = normals.astype(np.float16)
    np.savez_compressed(path, **arrays)


def load_samples(source) -> dict[str, tuple[Tensor, Tensor]]:
    """Per-link surface samples from a ``save_samples`` file (str, PathLike or ``importlib.resources`` file):
    link name -> (points (N, 3), unit normals (N, 3)), float64 tensors, in the file's link order."""
    if isinstance(source, str | os.PathLike):
        if not Path(source).is_file():
            raise FileNotFoundError(f"samples: no .npz file at {str(source)!r}")
        source = Path(source)
    with source.open("rb") as f, np.load(f) as data:
        links = [key[: -len(".points")] for key in data.files if key.endswith(".points")]
        arrays = {key: torch.from_numpy(data[key].astype(np.float64)) for key in data.files}
    unit = torch.nn.functional.normalize
    return {link: (arrays[f"{link}.points"], unit(arrays[f"{link}.normals"], dim=-1)) for link in links}
