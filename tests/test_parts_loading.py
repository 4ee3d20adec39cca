"""Parts loaded from files (meshes, scans, height grids) against the closed form they were made
from, and every bad input as its named error, raised before any simulation.

The truth is the blade (``BladeGeometry``: cubic section, tangent twist, so no method
reproduces it exactly), whose largest principal curvature is κ ≈ 7 1/m. Tolerances are the
issue's (heights 0.05 mm for meshes and grids, 0.3 mm for noisy scans; normals 1°) over the
finishing region (10 mm inside the edge, where a 15 mm pad's contact point can be); the
comments give the error each source is expected to have.
"""

import math

import numpy as np
import pytest
import trimesh
from parts_sources import contact_depth_errors, grid_mesh, noisy_scan, surface_errors

from planners.parts import (
    BladeGeometry,
    EmptyWorkpieceFileError,
    ImplausibleSizeError,
    NonFiniteDataError,
    NonManifoldMeshError,
    NoVisibleSurfaceError,
    OutOfReachError,
    SparseDataError,
    UnreadableWorkpieceFileError,
    Workpiece,
    WorkpieceError,
    WorkpieceFileNotFoundError,
    load_surface,
    load_workpiece,
)
from planners.parts.scan_file import read_points

TRUTH = BladeGeometry()
PLACEMENT = (0.85, 0.0, 0.05)
REGION_MARGIN_M = 0.01
MESH_NODES = (81, 201)  # 3 mm edges: facet sag κd²/8 ≈ 8 µm, facet tilt κd/2 ≈ 0.6°
BASE_Z_M = -0.08  # below the blade's lowest point (about -0.05 m)
SCAN_HOLE = (0.03, 0.1, 0.014)  # (x, y, radius) [m]: a 28 mm hole
GRID_SPACING_M = 2e-3


def truth_workpiece() -> Workpiece:
    return Workpiece.placed(TRUTH, PLACEMENT, "truth")


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """Every source, generated once: the solid mesh in four formats, an open surface, a noisy
    scan in four formats and a height grid in two."""
    root = tmp_path_factory.mktemp("parts")
    solid = grid_mesh(TRUTH, MESH_NODES, solid=True, base_z_m=BASE_Z_M)
    assert solid.is_watertight and solid.is_winding_consistent
    paths = {}
    for key, name, kind in [("stl", "solid.stl", "stl"), ("stl_ascii", "solid_ascii.stl",
                                                           "stl_ascii"),
                            ("obj", "solid.obj", "obj"), ("ply", "solid.ply", "ply")]:
        paths[key] = root / name
        solid.export(paths[key], file_type=kind)
    paths["open"] = root / "open.ply"
    grid_mesh(TRUTH, MESH_NODES, solid=False).export(paths["open"])
    points = noisy_scan(TRUTH, np.random.default_rng(0), hole=SCAN_HOLE)
    paths["xyz"] = root / "scan.xyz"
    np.savetxt(paths["xyz"], points)
    paths["csv"] = root / "scan.csv"
    np.savetxt(paths["csv"], points, delimiter=",", header="x,y,z", comments="")
    paths["scan_npy"] = root / "scan.npy"
    np.save(paths["scan_npy"], points)
    paths["scan_ply"] = root / "scan.ply"
    trimesh.PointCloud(points).export(paths["scan_ply"])
    x0, x1, y0, y1 = TRUTH.bounds_m
    nx = int(round((x1 - x0) / GRID_SPACING_M)) + 1
    ny = int(round((y1 - y0) / GRID_SPACING_M)) + 1
    x = (np.arange(nx) - 0.5 * (nx - 1)) * GRID_SPACING_M  # centred: the .npy convention
    y = (np.arange(ny) - 0.5 * (ny - 1)) * GRID_SPACING_M
    X, Y = np.meshgrid(x, y)
    paths["npz"] = root / "grid.npz"
    np.savez(paths["npz"], x=x * 1e3, y=y * 1e3, z=TRUTH.height(X, Y) * 1e3)  # in mm
    paths["grid_npy"] = root / "grid.npy"
    np.save(paths["grid_npy"], TRUTH.height(X, Y))
    return paths


def assert_matches_truth(surface, height_tol_m: float) -> dict:
    errors = surface_errors(surface, TRUTH, REGION_MARGIN_M)
    assert errors["inside_fraction"] == 1.0  # the whole finishing region is part of the model
    assert errors["max_height_m"] <= height_tol_m, errors
    assert errors["max_normal_deg"] <= 1.0, errors
    return errors


@pytest.mark.parametrize("key", ["stl", "stl_ascii", "obj", "ply"])
def test_solid_mesh_files_load_to_the_true_surface(files, key):
    """The visible side of a closed solid, ray-sampled at half the edge length and splined:
    heights within the facets' 8 µm sag (the spline through samples of a faceted surface
    adds about as much), normals within the facets' 0.6° tilt, smoothed by the spline."""
    loaded = load_surface(files[key])
    assert loaded.kind == "mesh" and loaded.diagnostics["solid"] == 1.0
    assert_matches_truth(loaded.surface, 5e-5)


def test_open_surface_mesh_loads_like_the_solid(files):
    loaded = load_surface(files["open"])
    assert loaded.kind == "mesh" and loaded.diagnostics["solid"] == 0.0
    assert_matches_truth(loaded.surface, 5e-5)


def test_noisy_scan_loads_to_the_true_surface_and_fills_its_hole(files):
    """σ = 0.2 mm noise at 1 point/mm², 3 % stray returns 2-30 mm off, a 28 mm hole: the local
    quadratic fit over a σ = 8 mm window (~400 points) leaves ~0.01 mm of noise, its
    curvature bias on the blade's cubic terms is ~h'''σ³ ≈ 0.01 mm, and the
    minimum-curvature fill bridges the hole within ~κ'r⁴ of the truth: all within 0.3 mm."""
    loaded = load_surface(files["xyz"])
    assert loaded.kind == "scan"
    assert loaded.diagnostics["holes_filled"] >= 1
    assert loaded.diagnostics["noise_m"] == pytest.approx(2e-4, rel=0.2)
    assert_matches_truth(loaded.surface, 3e-4)
    hx, hy, r = SCAN_HOLE
    t = np.linspace(0.0, 2.0 * np.pi, 60)
    px, py = hx + 0.9 * r * np.cos(t), hy + 0.9 * r * np.sin(t)
    assert np.abs(loaded.surface.height(px, py) - TRUTH.height(px, py)).max() <= 3e-4


@pytest.mark.parametrize("key", ["csv", "scan_npy", "scan_ply"])
def test_scan_formats_read_the_same_points(files, key):
    """.csv (with a header line), .npy and a face-less .ply give the .xyz file's points (the
    .xyz text holds 18 significant digits; trimesh writes .ply vertices as float32, rounded
    to half an ulp: 2⁻²⁴ of the largest coordinate)."""
    reference = read_points(files["xyz"])
    tolerance = 2.0**-24 * np.abs(reference).max() if key == "scan_ply" else 1e-15
    np.testing.assert_allclose(read_points(files[key]), reference, rtol=0.0, atol=tolerance)


@pytest.mark.parametrize("key", ["npz", "grid_npy"])
def test_height_grids_load_to_the_true_surface(files, key):
    """Samples of the truth 2 mm apart, splined: the interpolation error ~h⁽⁴⁾Δ⁴/384 is far
    below a micrometre, so heights within 0.05 mm and normals within 1° hold with margin.
    The .npz is in millimetres (units="mm"), the .npy in metres with its spacing given."""
    if key == "npz":
        loaded = load_surface(files[key], units="mm")
    else:
        loaded = load_surface(files[key], grid_spacing_m=GRID_SPACING_M)
    assert loaded.kind == "height grid"
    errors = assert_matches_truth(loaded.surface, 5e-5)
    assert errors["max_height_m"] <= 1e-6


@pytest.mark.parametrize("key", ["stl", "xyz", "npz"])
def test_closest_point_of_a_loaded_part_describes_the_truth(files, key):
    """The ``Workpiece`` contract on a loaded part: a point 5 mm off the true surface along its
    normal is 5 mm off the loaded one, its foot on the true surface, within the source's
    height tolerance (and the normals within 1°)."""
    tolerance = 3e-4 if key == "xyz" else 5e-5
    wp = load_workpiece(files[key], PLACEMENT, units="mm" if key == "npz" else "m")
    truth = truth_workpiece()
    rng = np.random.default_rng(7)
    x0, x1, y0, y1 = TRUTH.bounds_m
    for _ in range(30):
        x = rng.uniform(x0 + REGION_MARGIN_M, x1 - REGION_MARGIN_M)
        y = rng.uniform(y0 + REGION_MARGIN_M, y1 - REGION_MARGIN_M)
        foot, normal = truth.surface_point(x, y)
        result = wp.closest_point(foot + 0.005 * normal)
        assert result.signed_distance_m == pytest.approx(0.005, abs=tolerance)
        assert np.linalg.norm(result.point_world - foot) <= tolerance + 1e-5
        assert math.degrees(math.acos(min(1.0, float(result.normal_world @ normal)))) <= 1.0


@pytest.mark.parametrize("key", ["stl", "xyz", "npz"])
def test_heightfield_contact_lies_on_the_true_surface(files, key):
    """MuJoCo's heightfield built from the loaded surface, the pad pressed 0.3 mm into the
    *true* surface at 10 points: the deepest contact reports that depth to the loaded
    surface's error plus the heightfield's chord error (≤ 30 µm by its resolution rule):
    within 0.05 mm for a mesh or grid, 0.3 mm for the scan."""
    from planners.robot import load_robot
    from surface_finish_env import mjcf

    robot = load_robot("ur10")
    wp = load_workpiece(files[key], PLACEMENT, units="mm" if key == "npz" else "m")
    errors = contact_depth_errors(mjcf.build_model(robot, wp), robot, truth_workpiece(), 3e-4)
    assert np.abs(errors).max() <= (3e-4 if key == "xyz" else 5e-5)


# ---------------------------------------------------------------------------- bad inputs
def _write_bad(root, case):
    """The file (and load options) of a bad-input case."""
    solid = grid_mesh(TRUTH, (13, 31), solid=True, base_z_m=BASE_Z_M)
    if case == "missing":
        return root / "missing.stl", {}
    if case == "empty":
        path = root / "empty.stl"
        path.write_bytes(b"")
        return path, {}
    if case == "unparsable_ply":
        path = root / "broken.ply"
        path.write_text("ply\nformat nonsense\n")
        return path, {}
    if case == "unparsable_xyz":
        path = root / "broken.xyz"
        path.write_text("0.1 0.2 0.3\nfoo bar baz\n")
        return path, {}
    if case == "non_manifold_open_solid":  # a solid missing part of its bottom
        bottom = np.flatnonzero(solid.triangles_center[:, 2] < BASE_Z_M + 1e-9)
        broken = trimesh.Trimesh(solid.vertices, np.delete(solid.faces, bottom[:20], axis=0),
                                 process=False)
        path = root / "holed_solid.stl"
        broken.export(path)
        return path, {}
    if case == "non_manifold_edges":  # a fin: a third face on an edge of the solid
        a, b = solid.edges_unique[0]
        apex = solid.vertices[[a, b]].mean(axis=0) + [0.0, 0.0, 0.05]
        vertices = np.vstack([solid.vertices, apex])
        faces = np.vstack([solid.faces, [a, b, len(solid.vertices)]])
        path = root / "fin.obj"
        trimesh.Trimesh(vertices, faces, process=False).export(path)
        return path, {}
    if case == "nan_points":
        points = noisy_scan(TRUTH, np.random.default_rng(1), density_per_mm2=0.05)
        points[17, 1] = np.nan
        path = root / "nan.xyz"
        np.savetxt(path, points)
        return path, {}
    if case == "sparse_scan":  # 0.05 points/mm²: median spacing ~2.2 mm, some ~4 mm apart
        points = noisy_scan(TRUTH, np.random.default_rng(2), density_per_mm2=0.02)
        path = root / "sparse.npy"
        np.save(path, points)
        return path, {}
    if case == "scan_hole_too_wide":
        points = noisy_scan(TRUTH, np.random.default_rng(3), hole=(0.0, 0.0, 0.03))
        path = root / "wide_hole.npy"
        np.save(path, points)
        return path, {}
    if case == "mm_read_as_m":
        scaled = solid.copy()
        scaled.apply_scale(1000.0)
        path = root / "in_mm.stl"
        scaled.export(path)
        return path, {}
    if case == "out_of_reach":
        path = root / "far.stl"
        solid.export(path)
        return path, {"placement": (2.5, 0.0, 0.05)}
    if case == "no_visible_surface":  # a flat open sheet seen edge-on
        sheet = trimesh.Trimesh([[0, 0, 0], [0.2, 0, 0], [0.2, 0.2, 0], [0, 0.2, 0]],
                                [[0, 1, 2], [0, 2, 3]])
        path = root / "sheet.stl"
        sheet.export(path)
        return path, {"approach": (1.0, 0.0, 0.0)}
    raise AssertionError(case)


BAD_INPUTS = {
    "missing": WorkpieceFileNotFoundError,
    "empty": EmptyWorkpieceFileError,
    "unparsable_ply": UnreadableWorkpieceFileError,
    "unparsable_xyz": UnreadableWorkpieceFileError,
    "non_manifold_open_solid": NonManifoldMeshError,
    "non_manifold_edges": NonManifoldMeshError,
    "nan_points": NonFiniteDataError,
    "sparse_scan": SparseDataError,
    "scan_hole_too_wide": SparseDataError,
    "mm_read_as_m": ImplausibleSizeError,
    "out_of_reach": OutOfReachError,
    "no_visible_surface": NoVisibleSurfaceError,
}


@pytest.mark.parametrize("case", list(BAD_INPUTS))
def test_bad_input_is_its_named_error_before_any_simulation(tmp_path, monkeypatch, case):
    """Through ``gymnasium.make``: the named ``WorkpieceError`` (a ``ValueError``) names the
    file, and neither a plan is solved nor a MuJoCo model built first."""
    import gymnasium as gym

    import surface_finish_env  # noqa: F401
    from surface_finish_env import env as env_module

    def forbidden(*args, **kwargs):
        raise AssertionError("simulation or solve started before the input was checked")

    monkeypatch.setattr(env_module.mjcf, "build_model", forbidden)
    monkeypatch.setattr(env_module, "plan_weave_task", forbidden)
    path, options = _write_bad(tmp_path, case)
    with pytest.raises(BAD_INPUTS[case]) as raised:
        gym.make("SurfaceFinish-v1", workpiece=str(path), **options)
    assert isinstance(raised.value, WorkpieceError) and isinstance(raised.value, ValueError)
    assert path.name in str(raised.value)
