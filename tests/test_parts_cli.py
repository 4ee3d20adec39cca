"""``surface-finish waypoints --workpiece FILE --placement ...``: a part file works; a bad one
is one line on stderr and exit status 2."""

import numpy as np
import pytest
from parts_sources import grid_mesh

from baselines.cli import main
from planners.parts import SaddlePanel


@pytest.fixture(scope="module")
def mesh_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("cli_parts") / "saddle.obj"
    grid_mesh(SaddlePanel(), (61, 81), solid=True, base_z_m=0.0).export(path)
    return path


def test_waypoints_on_a_mesh_file_at_a_placement(tmp_path, mesh_file, capsys):
    """A mesh file rotated a quarter turn about z: IK solves every waypoint of its weave."""
    out = tmp_path / "wp.npy"
    assert main(["waypoints", "--count", "8", "--workpiece", str(mesh_file), "--placement",
                 "0.8", "0.1", "0.0", "0", "0", "1.5707963267948966", "--out", str(out)]) == 0
    q = np.load(out)
    assert q.shape == (8, 6) and np.all(np.isfinite(q))
    assert "saddle.obj" in capsys.readouterr().out


@pytest.mark.parametrize("argv, message", [
    (["--workpiece", "no_such_part.stl"], "no_such_part.stl: the part file does not exist"),
    (["--workpiece", "teapot"], "teapot: neither a built-in part"),
    (["--placement", "3.0", "0", "0"], "beyond its reach"),
])
def test_bad_part_is_one_line_and_exit_2(tmp_path, mesh_file, capsys, argv, message):
    if "--workpiece" not in argv:
        argv = ["--workpiece", str(mesh_file), *argv]
    out = tmp_path / "wp.npy"
    assert main(["waypoints", *argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("surface-finish waypoints: ")
    assert message in err
    assert not out.exists()


def test_waypoints_on_a_npy_height_grid_with_its_spacing(tmp_path, capsys):
    """A bare .npy height grid needs its node spacing: with --grid-spacing it is the part
    (its weave's waypoints solve); without, a named error says what is missing."""
    surface = SaddlePanel()
    x0, x1, y0, y1 = surface.bounds_m
    spacing = 0.002
    X, Y = np.meshgrid(np.arange(x0, x1 + 1e-12, spacing), np.arange(y0, y1 + 1e-12, spacing))
    grid = tmp_path / "saddle.npy"
    np.save(grid, surface.height(X, Y))
    out = tmp_path / "wp.npy"
    argv = ["waypoints", "--count", "8", "--workpiece", str(grid), "--out", str(out)]
    assert main([*argv, "--grid-spacing", str(spacing)]) == 0
    assert np.load(out).shape == (8, 6)
    capsys.readouterr()
    out.unlink()
    assert main(argv) == 2
    assert "grid_spacing_m" in capsys.readouterr().err and not out.exists()
