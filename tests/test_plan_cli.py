"""``surface-finish plan`` in-process through ``baselines.cli.main``."""

from __future__ import annotations

import json

import numpy as np
import pytest
from planner_cases import ik_waypoints

from baselines.cli import main
from planners.robot import load_robot
from planners.trajectory.collocation import nlp_variable_count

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
               "--method", "collocation", "--curvature-bound", "off",
               "--intervals-per-stage", "4", "--torque-fraction", "0.6", "--out", str(out),
               "--json", str(summary)])
    assert rc == 0
    info = json.loads(summary.read_text())
    assert SUMMARY_KEYS <= set(info)
    assert info["success"] and info["solver_status"] == "Solve_Succeeded"
    assert info["n_variables"] == nlp_variable_count(6, 3, 4)  # the size printed up front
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
    points = data["path_points"]
    steps = np.linalg.norm(np.diff(points, axis=0), axis=1)
    # equal arc-length samples: a chord is shorter than its arc by (step κ)² / 24, κ the
    # discrete (Menger) curvature through its end points and a neighbour: the path's own
    # bending (up to ~500 1/m on this coarse plan: 4 intervals per stage, no curvature bound).
    # The first and last chords are left out: the path leaves each rest end in a curl tighter
    # than one step, which three points do not resolve.
    a, b, c = points[:-2], points[1:-1], points[2:]
    menger = 2.0 * np.linalg.norm(np.cross(b - a, c - a), axis=1) / (
        np.linalg.norm(b - a, axis=1) * np.linalg.norm(c - b, axis=1)
        * np.linalg.norm(c - a, axis=1))
    kappa = np.maximum(menger[:-1], menger[1:])  # chords 1 .. M-2
    inner = steps[1:-1]
    arc = np.median(inner)  # most chords: within 1e-5 of their arc
    # (step κ)² / 12: twice the chord-arc defect, as the three-point κ underestimates a peak
    np.testing.assert_array_less(np.abs(inner - arc), arc * ((inner * kappa) ** 2 / 12.0 + 1e-4))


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


@pytest.mark.parametrize("out, json_out, named", [
    ("missing/plan.npz", None, "missing"), ("plan_noext", None, ".npz"),
    ("plan.npz", "missing/summary.json", "missing"), ("plan.npz", "summary.txt", ".json")])
def test_plan_output_paths_are_checked_before_the_solve(waypoints_file, tmp_path, capsys,
                                                        monkeypatch, out, json_out, named):
    """A missing folder or a wrong suffix is named before any solve (the planner is never
    called) and nothing is written; no suffix is appended silently."""
    import planners.trajectory.collocation as optimization

    def never(*args, **kwargs):
        raise AssertionError("the planner ran before the output paths were checked")

    monkeypatch.setattr(optimization, "plan_time_optimal", never)
    argv = ["plan", "--robot", "ur5", "--waypoints", str(waypoints_file),
            "--out", str(tmp_path / out)]
    if json_out is not None:
        argv += ["--json", str(tmp_path / json_out)]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("surface-finish plan: ") and named in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ([] if "missing" not in out else [])


@pytest.mark.parametrize("option", ["--dense-per-interval", "--intervals-per-stage"])
def test_plan_rejects_counts_below_one(waypoints_file, tmp_path, capsys, option):
    with pytest.raises(SystemExit) as exc:
        main(["plan", "--waypoints", str(waypoints_file), "--out", str(tmp_path / "o.npz"),
              option, "0"])
    assert exc.value.code == 2 and "must be >= 1" in capsys.readouterr().err


def test_plan_keeps_the_old_file_when_the_write_is_cut_short(waypoints_file, tmp_path):
    """With the file size capped (``ulimit -f``: the write fails with EFBIG) the previous plan
    survives intact and no partial file is left beside it."""
    import subprocess
    import sys

    out = tmp_path / "plan.npz"
    out.write_bytes(b"previous plan")
    script = ("import resource, signal, sys; signal.signal(signal.SIGXFSZ, signal.SIG_IGN); "
              "resource.setrlimit(resource.RLIMIT_FSIZE, (2048, 2048)); "
              "from baselines.cli import main; sys.exit(main(sys.argv[1:]))")
    result = subprocess.run([sys.executable, "-c", script, "plan", "--robot", "ur5",
                             "--waypoints", str(waypoints_file), "--method", "collocation",
                             "--curvature-bound", "off", "--intervals-per-stage", "4",
                             "--out", str(out), "--no-jit-cache"],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 2
    assert "cannot write" in result.stderr and "unchanged" in result.stderr
    assert out.read_bytes() == b"previous plan"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["plan.npz"]


def test_plan_defaults_are_the_planners():
    """The CLI's defaults (and the values its --help quotes) are ``plan_time_optimal``'s and,
    where both planners take them, ``PathParameterOptions``'."""
    import argparse
    import inspect

    from baselines.cli import build_parser
    from planners.trajectory.collocation import plan_time_optimal
    from planners.trajectory.path_parameter import PathParameterOptions

    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    plan = sub.choices["plan"]
    signature = inspect.signature(plan_time_optimal).parameters
    for option, parameter in (("torque_fraction", "torque_fraction"),
                              ("intervals_per_stage", "intervals_per_stage"),
                              ("path_tolerance", "path_tolerance_m")):
        action = next(a for a in plan._actions if a.dest == option)
        assert action.default == signature[parameter].default, option
        assert f"default {action.default}" in action.help, option
        if option != "intervals_per_stage":  # collocation's n_p only
            assert action.default == getattr(PathParameterOptions, parameter), option
    method = next(a for a in plan._actions if a.dest == "method")
    bound = next(a for a in plan._actions if a.dest == "curvature_bound")
    assert method.default == "collocation" and bound.default is None  # the method's own
    assert signature["curvature_bound"].default is None  # "off for collocation"
    assert PathParameterOptions().curvature_bound is not None  # "on for path-parameter"


def test_plan_prints_its_size_first_and_stops_cleanly_on_ctrl_c(waypoints_file, tmp_path,
                                                                capsys, monkeypatch):
    """The problem's size is printed before the solve starts; Ctrl-C during the solve ends
    the command with status 130 and writes nothing."""
    import planners.trajectory.collocation as optimization

    def interrupted(*args, **kwargs):
        assert "variables" in capsys.readouterr().err  # printed before the solve
        raise KeyboardInterrupt

    monkeypatch.setattr(optimization, "plan_time_optimal", interrupted)
    out = tmp_path / "o.npz"
    assert main(["plan", "--robot", "ur5", "--waypoints", str(waypoints_file),
                 "--method", "collocation", "--out", str(out)]) == 130
    assert "interrupted" in capsys.readouterr().err and not out.exists()


def test_plan_with_the_path_parameter_method_writes_the_same_files(tmp_path):
    """``--method path-parameter``: the same output keys as collocation, its method in the
    summary, and the plan exportable (eq. 12's midpoints in the file); its figures against
    collocation are tests/test_path_parameter.py's."""
    from planners.parts import default_workpiece
    from planners.programs import weave_waypoints

    wp = tmp_path / "wp.npy"
    np.save(wp, weave_waypoints(load_robot("ur5"), 7, default_workpiece("ur5")).q)
    out, summary = tmp_path / "pp.npz", tmp_path / "pp.json"
    assert main(["plan", "--robot", "ur5", "--waypoints", str(wp), "--method", "path-parameter",
                 "--out", str(out), "--json", str(summary)]) == 0
    data = json.loads(summary.read_text())
    assert data["method"] == "path-parameter" and data["success"]
    with np.load(out) as f:
        assert NPZ_KEYS <= set(f.files) and {"qd_mid", "qdd_mid"} <= set(f.files)
    assert main(["export", str(out), "--out", str(tmp_path / "t.csv")]) == 0
