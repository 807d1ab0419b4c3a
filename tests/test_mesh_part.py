"""CAD parts: a mesh file as the part's surface and path, and every bad input refused by name."""

import os

import numpy as np
import pytest

from conftest import QUIET, train
from grind_mjx.control import EpisodeParams
from grind_mjx.task import mesh_part, surfaces
from grind_mjx.task.config import CellConfig, MeshConfig
from grind_mjx.twin.cell import Cell
from grind_mjx.twin.twin import Twin

SIZE_MM = (120.0, 80.0)
PATH_XY_M = ((-0.04, -0.01), (0.0, 0.012), (0.04, -0.005))


def crowned_top_mm(x, y):
    """A cambered, twisted crown (mm): 14 mm high at its crest, slopes up to about 25 degrees."""
    return 20.0 + 14.0 * (1.0 - ((y - 0.1 * x) / 45.0) ** 2) + 1.5 * np.sin(x / 15.0)


def solid_from_top(top, size_mm=SIZE_MM, cells=(60, 40)):
    """The part of top surface `top(x, y)` (mm) as a closed mesh in millimetres, placed off its
    file's origin (a CAD part is seldom at its own)."""
    return mesh_part.closed_solid(top, size_mm, cells, offset=(250.0, -40.0, 7.0))


def write_mesh(path, vertices, faces):
    import trimesh

    trimesh.Trimesh(vertices, faces, process=False).export(path)
    return str(path)


@pytest.fixture(scope="module")
def crowned(tmp_path_factory):
    folder = tmp_path_factory.mktemp("meshes")
    vertices, faces = solid_from_top(crowned_top_mm)
    return {kind: write_mesh(folder / f"crowned.{kind}", vertices, faces)
            for kind in ("stl", "obj", "ply")}


def _mesh_cfg(path, **fields):
    return MeshConfig(path=path, unit_m=0.001, waypoints_xy_m=PATH_XY_M, **fields)


def test_a_mesh_in_millimetres_becomes_the_parts_surface(crowned):
    surface = mesh_part.mesh_surface(_mesh_cfg(crowned["stl"]))
    np.testing.assert_allclose(surface.extent_xy_m, np.array(SIZE_MM) / 1000, atol=1e-12)
    # the box's centre at the mount's centre, the lowest point on the mount
    np.testing.assert_allclose(surface.vertices_m[:, 2].min(), mesh_part.BASE_Z_M)
    centre = (surface.vertices_m.min(0) + surface.vertices_m.max(0))[:2] / 2
    np.testing.assert_allclose(centre, surfaces.PART_CENTRE_XY_M, atol=1e-12)
    assert surface.covered.all()
    # the grid holds the CAD top: at every node 5 mm or more in from the edge, within 0.05 mm
    # (the facets' own chord error, and their smoothing over 1 mm)
    rows, cols = surface.grid_m.shape
    x = surface.origin_xy_m[0] + np.arange(cols) * surface.step_xy_m[0]
    y = surface.origin_xy_m[1] + np.arange(rows) * surface.step_xy_m[1]
    gx, gy = np.meshgrid(x - surfaces.PART_CENTRE_XY_M[0], y - surfaces.PART_CENTRE_XY_M[1])
    inside = (np.abs(gx) < 0.055) & (np.abs(gy) < 0.035)
    want = mesh_part.BASE_Z_M + crowned_top_mm(gx * 1000, gy * 1000) / 1000
    assert np.abs(surface.grid_m - want)[inside].max() < 5e-5


def test_stl_obj_and_ply_give_the_same_part(crowned):
    grids = [mesh_part.mesh_surface(_mesh_cfg(crowned[k])).grid_m for k in ("stl", "obj", "ply")]
    np.testing.assert_allclose(grids[1], grids[0], atol=1e-6)  # STL stores float32
    np.testing.assert_allclose(grids[2], grids[0], atol=1e-6)


def test_a_cam_path_file_teaches_the_same_path(crowned, tmp_path):
    surface = mesh_part.mesh_surface(_mesh_cfg(crowned["stl"]))
    file_xy = (np.array(PATH_XY_M) * 1000 + [250.0, -40.0])  # the file's frame, mm
    z = [crowned_top_mm(x, y) + 7.0 for x, y in np.array(PATH_XY_M) * 1000]
    csv = tmp_path / "path.csv"
    csv.write_text("x_mm,y_mm,z_mm\n" + "".join(f"{x},{y},{zz}\n" for (x, y), zz in
                                                 zip(file_xy, z)))
    cfg = MeshConfig(path=crowned["stl"], unit_m=0.001, path_file=str(csv))
    np.testing.assert_allclose(mesh_part.taught_path_xy(cfg, surface),
                               np.array(PATH_XY_M) + surfaces.PART_CENTRE_XY_M, atol=1e-9)
    csv.write_text("".join(f"{x},{y},{zz + 3.0}\n" for (x, y), zz in zip(file_xy, z)))
    with pytest.raises(ValueError, match=r"mesh.path_file.*point 0 lies \+3.0\d mm off"):
        mesh_part.taught_path_xy(cfg, surface)
    csv.write_text("".join(f"{x},{y},{zz},0,0,-1\n" for (x, y), zz in zip(file_xy, z)))
    with pytest.raises(ValueError, match="a tool axis per point is not read"):
        mesh_part.taught_path_xy(cfg, surface)


def test_the_tool_follows_a_mesh_parts_normal(crowned):
    cell = Cell.build("mesh", mesh=_mesh_cfg(crowned["stl"]), tool_axis="normal", **QUIET)
    trace = Twin(cell).rollout(EpisodeParams(0.0, 2000.0, 0.3, 10.0, np.zeros(6)),
                               np.zeros(200))
    assert trace["in_contact"].all()
    assert trace["tool_normal_angle_deg"].max() <= 1.0
    normals = np.ptp(trace["wrench_raw"][:, :2], axis=0).max()
    assert normals > 0.3  # the crown turns the tool, and its weight in the sensor


def _steep_top(x, y):
    return 60.0 + y * np.tan(np.radians(60.0))  # a face sloping 60 degrees


@pytest.mark.parametrize("case,words", [
    ("garbage", "will not load"),
    ("downward", "no upward-facing surface"),
    ("off_path", "point 2 at (0.0700"),
    ("holed", "no upward-facing surface under the head"),
    ("metres", "units look wrong"),
    ("grid", "more than the 1024 allowed"),
    ("steep", "would strike the part"),
])
def test_a_bad_mesh_is_refused_naming_the_file(tmp_path, crowned, case, words):
    vertices, faces = solid_from_top(crowned_top_mm)
    path, fields, waypoints = crowned["stl"], {}, PATH_XY_M
    if case == "garbage":
        path = str(tmp_path / "broken.stl")
        with open(path, "wb") as f:
            f.write(b"solid nothing\nthis is not a mesh\n" * 3)
    elif case == "downward":
        # only the bottom and the walls: nothing faces up
        path = write_mesh(tmp_path / "down.stl", vertices, _downward_only(vertices, faces))
    elif case == "off_path":
        waypoints = PATH_XY_M[:2] + ((0.07, 0.0),)
    elif case == "holed":
        centre = vertices[:, :2].mean(0)
        keep = ~np.all(np.linalg.norm(vertices[faces][:, :, :2] - centre, axis=2) < 12.0, axis=1)
        path = write_mesh(tmp_path / "holed.stl", vertices, faces[keep])
    elif case == "metres":
        fields = {"unit_m": 1.0}
        waypoints = ((-40.0, 0.0), (40.0, 0.0))
    elif case == "grid":
        fields = {"grid_step_m": 0.0001}
    elif case == "steep":
        steep_v, steep_f = solid_from_top(_steep_top)
        path = write_mesh(tmp_path / "steep.stl", steep_v, steep_f)
        waypoints = ((-0.044, 0.0), (0.044, 0.0))
    cfg = MeshConfig(path=path, unit_m=fields.pop("unit_m", 0.001), waypoints_xy_m=waypoints,
                     **fields)
    with pytest.raises(ValueError) as err:
        Cell.build("mesh", mesh=cfg)
    assert words in str(err.value)
    assert os.path.basename(path) in str(err.value) or case == "off_path"


def _downward_only(vertices, faces):
    tri = vertices[faces]
    up = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])[:, 2] > 0
    return faces[~up]


def test_a_bad_mesh_fails_train_py_before_anything_is_written(tmp_path):
    path = tmp_path / "broken.stl"
    path.write_bytes(b"not a mesh at all")
    run_dir = tmp_path / "run"
    out = train(["--ppo.workpieces", "mesh", "--env.mesh.path", str(path),
                 "--env.mesh.unit_m", "0.001", "--env.mesh.waypoints_xy_m", "-0.02", "0",
                 "0.02", "0", "--run-dir", str(run_dir)], timeout=300)
    assert out.returncode != 0
    assert "broken.stl" in out.stderr and "will not load" in out.stderr
    assert not run_dir.exists() or not os.listdir(run_dir)


def test_the_run_directory_keeps_a_copy_of_the_mesh(tmp_path, crowned):
    from grind_mjx.training.run_config import PPOConfig, RunConfig
    from grind_mjx.training.run_dir import stage_user_files

    env = CellConfig(mesh=_mesh_cfg(crowned["ply"]))
    run_cfg = RunConfig(env=env, ppo=PPOConfig(workpieces=("mesh",)))
    staged = stage_user_files(run_cfg, str(tmp_path))
    assert staged.env.mesh.path == "part_mesh.ply"
    with open(crowned["ply"], "rb") as original:
        assert (tmp_path / "part_mesh.ply").read_bytes() == original.read()


def test_mesh_fields_are_checked_by_name():
    with pytest.raises(ValueError, match="mesh.path must name"):
        CellConfig().validate(parts=("mesh",))
    with pytest.raises(ValueError, match="mesh: give the taught path"):
        CellConfig(mesh=MeshConfig(path="part.stl")).validate(parts=("mesh",))
    with pytest.raises(ValueError, match="mesh.unit_m"):
        CellConfig(mesh=MeshConfig(path="part.stl", unit_m=0.0, waypoints_xy_m=PATH_XY_M)
                   ).validate(parts=("mesh",))


def test_the_facets_creases_are_smoothed_away(tmp_path):
    """A crown exported as coarse 6 mm facets: the taught normal along the path turns in
    steps at the creases, which the smoothing over the facets' size removes, and the smoothed
    surface stays within 0.1 mm of the facets."""
    from grind_mjx import control

    vertices, faces = mesh_part.closed_solid(crowned_top_mm, SIZE_MM, (20, 13))
    path = write_mesh(tmp_path / "coarse.stl", vertices, faces)
    turns, grids = {}, {}
    for smooth in (False, True):
        cell = Cell.build("mesh", mesh=_mesh_cfg(path, facet_smoothing=smooth),
                          tool_axis="normal")
        nominal = control.nominal_params()
        walk = control.episode_path(cell.consts, nominal, np)
        axes = np.array([control.tool_rotation_at(cell.consts, nominal, walk, a, cell.cfg, np)
                         [:, 2] for a in np.arange(0.0, 0.08, 2e-4)])
        turns[smooth] = np.degrees(np.arccos(np.clip(np.sum(axes[1:] * axes[:-1], 1), -1, 1)))
        grids[smooth] = cell.parts[0].grid_m
    assert turns[True].max() < 0.5 * turns[False].max(), (turns[True].max(), turns[False].max())
    # against the crown the facets stand for, 10 mm in from the edge: the smoothing's error
    # is of the facets' own (their chords' sagitta), no more than twice it
    surface = mesh_part.mesh_surface(_mesh_cfg(path))
    rows, cols = surface.grid_m.shape
    gx, gy = np.meshgrid(surface.origin_xy_m[0] + np.arange(cols) * surface.step_xy_m[0]
                         - surfaces.PART_CENTRE_XY_M[0],
                         surface.origin_xy_m[1] + np.arange(rows) * surface.step_xy_m[1]
                         - surfaces.PART_CENTRE_XY_M[1])
    inner = (np.abs(gx) < 0.05) & (np.abs(gy) < 0.03)
    crown = mesh_part.BASE_Z_M + crowned_top_mm(gx * 1000, gy * 1000) / 1000
    error = {k: np.abs(g - crown)[inner].max() for k, g in grids.items()}
    assert error[True] <= 2 * error[False], error
