"""``surface-finish plan`` in-process through ``baselines.cli.main``."""

from __future__ import annotations

import json

import numpy as np
import pytest
from planner_cases import ik_waypoints

from baselines.cli import main
from planners.robot import load_robot

SUMMARY_KEYS = {"success", "solver_status", "iterations", "speed_mps", "duration_s",
                "solve_time_s", "n_variables", "n_constraints", "torque_fraction",
                "tcp_offset_m", "velocity_limits", "acceleration_limits", "max_path_deviation_m"}
NPZ_KEYS = {"t_grid", "q_grid", "qd_grid", "qdd_grid", "tau_grid", "waypoint_index",
            "speed_constrained", "t_dense", "q_dense", "qd_dense", "qdd_dense", "path_points"}


@pytest.fixture(scope="module")
def waypoints_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("wp") / "wp.npy"
    np.save(path, ik_waypoints(load_robot("ur5"), 4, scale=0.3))
    return path


def test_plan_writes_npz_and_summary(waypoints_file, tmp_path):
    out, summary = tmp_path / "out.npz", tmp_path / "summary.json"
    rc = main(["plan", "--robot", "ur5", "--waypoints", str(waypoints_file),
               "--intervals-per-stage", "4", "--torque-fraction", "0.6", "--out", str(out),
               "--json", str(summary)])
    assert rc == 0
    info = json.loads(summary.read_text())
    assert SUMMARY_KEYS <= set(info)
    assert info["success"] and info["solver_status"] == "Solve_Succeeded"
    assert info["torque_fraction"] == 0.6 and len(info["tcp_offset_m"]) == 3
    assert info["max_path_deviation_m"] < 2e-3
    data = np.load(out)
    assert NPZ_KEYS <= set(data.files)
    k = data["t_grid"].size
    assert k == 3 * 4 + 1
    assert data["q_grid"].shape == data["tau_grid"].shape == (k, 6)
    assert data["speed_constrained"].dtype == bool and data["speed_constrained"].shape == (k,)
    np.testing.assert_allclose(data["q_grid"][data["waypoint_index"]], np.load(waypoints_file),
                               atol=1e-8)
    assert data["t_dense"].size == data["q_dense"].shape[0] == 10 * (k - 1) + 1
    assert info["duration_s"] == pytest.approx(data["t_grid"][-1])
    steps = np.linalg.norm(np.diff(data["path_points"], axis=0), axis=1)
    # equal arc-length samples: chords shorter than the arcs by (step κ)² / 24 < 1e-3
    np.testing.assert_allclose(steps, steps.max(), rtol=1e-3)


def test_plan_bad_waypoints_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.npy"
    wp = np.zeros((3, 6))
    wp[1, 2] = np.nan
    np.save(bad, wp)
    rc = main(["plan", "--robot", "ur5", "--waypoints", str(bad), "--out",
               str(tmp_path / "o.npz")])
    assert rc == 2
    assert "waypoint 1 joint elbow_joint is not finite" in capsys.readouterr().err
    assert not (tmp_path / "o.npz").exists()


def test_plan_missing_file_exit_2(tmp_path, capsys):
    rc = main(["plan", "--waypoints", str(tmp_path / "nope.npy"), "--out",
               str(tmp_path / "o.npz")])
    assert rc == 2
    assert "cannot read waypoints" in capsys.readouterr().err
