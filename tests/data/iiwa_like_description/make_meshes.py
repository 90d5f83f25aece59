"""Writes meshes/collision/* for iiwa_like.urdf: one capsule per link, from the joint's origin to the next joint's
(the link offsets of tests/data/iiwa_like_description/urdf/iiwa_like.urdf), in STL, OBJ and DAE files, one of them
in millimetres. Made with trimesh (and pycollada for DAE): `python make_meshes.py` in this folder. The meshes are
torchfabrics' own (MIT), not KUKA's."""

from pathlib import Path

import numpy as np
import trimesh

# link: (radius m, length m along the link's z, file name, unit scale)
LINKS = {
    "link_0": (0.09, 0.1575, "link_0.stl", 1000.0),  # written in mm, read with scale="0.001 0.001 0.001"
    "link_1": (0.07, 0.2025, "link_1.stl", 1.0),
    "link_2": (0.07, 0.2045, "link_2.stl", 1.0),
    "link_3": (0.07, 0.2155, "link_3.obj", 1.0),
    "link_4": (0.07, 0.1845, "link_4.obj", 1.0),
    "link_5": (0.065, 0.2155, "link_5.dae", 1.0),
    "link_6": (0.06, 0.081, "link_6.dae", 1.0),
    "link_7": (0.045, 0.126, "link_7.obj", 1.0),
}

if __name__ == "__main__":
    folder = Path(__file__).parent / "meshes" / "collision"
    for radius, length, name, unit in LINKS.values():
        mesh = trimesh.creation.capsule(height=length, radius=radius, count=[10, 10])
        mesh.apply_translation([0.0, 0.0, length / 2])
        mesh.apply_scale(unit)
        mesh.vertices = np.round(mesh.vertices, 6)
        mesh.export(folder / name)
    tool = trimesh.creation.box(extents=[0.06, 0.04, 0.08])
    tool.apply_translation([0.0, 0.0, 0.04])
    (folder / "tool.stl").write_bytes(trimesh.exchange.stl.export_stl_ascii(tool).encode())
