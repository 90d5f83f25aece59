"""Fit collision spheres to a URDF's link geometry from a shell and write them as a spheres YAML.

``python -m torchfabrics.robots.urdf_spheres ROBOT.urdf --end-link LINK [--package-dir NAME=FOLDER ...]
[--ready Q1 Q2 ...] [--margin M] --out spheres.yaml [--figure spheres.png]`` (see ``torchfabrics.robots.collision``);
prints the sphere counts per link, the fit time, the self-collision pairs and the coverage of fresh surface samples;
``--figure`` also draws the spheres over the links (``torchfabrics.robots.figure``). Load the result with
``load_urdf(ROBOT.urdf, end_link=LINK, spheres="spheres.yaml")``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import torch

from .collision import MARGIN, SAMPLES, coverage, fit_collision_spheres, link_spheres, spheres_text
from .urdf import load_urdf


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description="fit collision spheres to a URDF's link geometry")
    parser.add_argument("urdf", type=Path)
    parser.add_argument("--end-link", default=None)
    parser.add_argument("--root-link", default=None)
    parser.add_argument("--package-dir", action="append", default=[], metavar="NAME=FOLDER",
                        help="folder of a package:// package (repeatable)")  # fmt: skip
    parser.add_argument("--ready", type=float, nargs="+", help="the ready pose (rad; default: mid-limits), where "
                        "the self-collision pairs must not touch")  # fmt: skip
    parser.add_argument("--margin", type=float, default=MARGIN)
    parser.add_argument("--samples", type=int, default=SAMPLES)
    parser.add_argument("--out", type=Path, required=True, help="the spheres YAML to write")
    parser.add_argument("--figure", type=Path, default=None, help="also a PNG of the spheres over the links")
    args = parser.parse_args(argv)
    dirs = dict(item.split("=", 1) for item in args.package_dir)
    torch.set_num_threads(1)
    robot = load_urdf(args.urdf, args.end_link, args.root_link, ready=args.ready, package_dirs=dirs)
    start = time.perf_counter()
    collision = fit_collision_spheres(robot, margin=args.margin, samples=args.samples)
    seconds = time.perf_counter() - start
    per_link, pairs = link_spheres(collision)
    header = (
        f"Collision spheres of {args.urdf.name} (end link {robot.end_link}), fitted to its link geometry by\n"
        f"`python -m torchfabrics.robots.urdf_spheres` (margin {args.margin} m, {args.samples} samples per link;\n"
        f"self-collision pairs apart at the ready pose {[round(v, 4) for v in robot.ready.tolist()]})."
    )
    args.out.write_text(spheres_text(collision, header, robot))
    outside, worst = coverage(robot, collision)
    counts = ", ".join(f"{link}: {len(r)}" for link, (_, r) in per_link.items())
    print(f"{len(collision.links)} spheres ({counts}) in {seconds:.1f} s; {len(pairs)} self-collision link pairs")
    print(f"fresh surface samples outside every sphere: {outside:.3%}, worst {1000 * worst:+.1f} mm; wrote {args.out}")
    if args.figure is not None:
        from .figure import spheres_figure  # matplotlib, imported only for a figure

        spheres_figure(robot.with_spheres(collision), path=args.figure)
        print(f"wrote {args.figure}")


if __name__ == "__main__":
    main()
