"""Writes the CAD parts shipped in assets/parts/ (binary STL, millimetres), from formulas.

    python assets/parts/make_parts.py

blade_section.stl: a 140 x 90 mm cast blade section, 34 mm high: a crown whose crest line
twists across the part, a ripple along it and a boss, slopes up to about 30 degrees; its
CAD origin is off its corner, as an exported part's often is.
"""

import os

import numpy as np
import trimesh

from grind_mjx.task.mesh_part import closed_solid

HERE = os.path.dirname(os.path.abspath(__file__))


def blade_top_mm(x, y):
    crown = 16.0 * (1.0 - ((y - 0.12 * x) / 50.0) ** 2)
    boss = 3.0 * np.exp(-((x - 20.0) ** 2 + (y + 10.0) ** 2) / 400.0)
    return 18.0 + crown + 2.5 * np.sin(x / 18.0) + boss


def main() -> None:
    vertices, faces = closed_solid(blade_top_mm, (140.0, 90.0), (56, 36),
                                   offset=(70.0, 45.0, 0.0))
    path = os.path.join(HERE, "blade_section.stl")
    trimesh.Trimesh(vertices, faces, process=False).export(path)
    print(f"wrote {path}: {len(faces)} triangles")


if __name__ == "__main__":
    main()
