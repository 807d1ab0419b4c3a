"""Offscreen pictures of the cell (optional: needs OpenGL through EGL or OSMesa).

    python -m grind_mjx.render [--workpiece curved] [--out docs/cell.png]

Install the optional extra with `pip install -e ".[render]"` and a Mesa OpenGL
(`apt-get install libegl1 libosmesa6`); pick the backend with MUJOCO_GL=egl or osmesa. Where
no OpenGL is available the command says so and exits with code 3, drawing nothing.
"""

from __future__ import annotations

import argparse
import os
import sys


def render_cell(workpiece: str, out_png: str, width: int = 640, height: int = 480) -> None:
    import matplotlib.image
    import mujoco

    from grind_mjx.cell import Cell
    from grind_mjx.control import EpisodeParams
    from grind_mjx.twin import Twin

    cell = Cell.build(workpiece)
    twin = Twin(cell)
    twin.rollout(EpisodeParams(0.0, 2000.0, 0.3, 10.0, [0.0] * 6), __import__("numpy").zeros(60))
    cam = mujoco.MjvCamera()
    cam.lookat[:] = [0.42, 0.0, 0.32]
    cam.distance, cam.azimuth, cam.elevation = 1.25, 135.0, -18.0
    opt = mujoco.MjvOption()
    opt.geomgroup[:] = 1
    with mujoco.Renderer(twin.model, height, width) as renderer:
        renderer.update_scene(twin.data, camera=cam, scene_option=opt)
        pixels = renderer.render()
    matplotlib.image.imsave(out_png, pixels)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description="Render the grinding cell to a PNG.")
    parser.add_argument("--workpiece", default="curved", choices=["planar", "curved"])
    parser.add_argument("--out", default="docs/cell.png")
    args = parser.parse_args(argv)
    os.environ.setdefault("MUJOCO_GL", "egl")
    try:
        render_cell(args.workpiece, args.out)
    except Exception as exc:  # noqa: BLE001 - any GL failure means: no OpenGL here
        print(f"no OpenGL context could be made ({type(exc).__name__}: {exc}); install Mesa "
              f"(apt-get install libegl1 libosmesa6) and set MUJOCO_GL=egl or osmesa. "
              f"Nothing was drawn.", file=sys.stderr)
        return 3
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
