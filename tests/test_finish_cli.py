"""``surface-finish finish``: bad input named before any work; a small program end to end."""

import json

import numpy as np
import pytest

from baselines.cli import main

SUMMARY_KEYS = ("n_waypoints", "n_passes", "path_length_m", "speed_mps", "duration_s",
                "turn_time_s", "plan_wall_s", "completion_rate", "force_rmse_N", "path_rmse_m",
                "coverage_fraction", "removal_depth_mean_m", "removal_depth_cov",
                "removed_volume_m3", "preston_coefficient")


@pytest.mark.parametrize("extra, message", [
    (["--step-over", "0.03"], "contact diameter"),
    (["--margin", "0.2"], "leaves no region"),
    (["--placement", "2.5", "0", "0.05"], "reach"),
    (["--gap-size", "-0.01"], "gap_size_m"),
])
def test_bad_input_is_one_line_exit_2_before_any_work(tmp_path, capsys, extra, message):
    out = tmp_path / "run"
    code = main(["finish", "--robot", "ur10", "--workpiece", "blade", "--out", str(out),
                 *extra])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert err[-1].startswith("surface-finish finish: ") and message in err[-1]
    assert not out.exists()  # nothing written


def test_output_folder_checked_first(tmp_path, capsys):
    code = main(["finish", "--out", str(tmp_path / "missing" / "run")])
    assert code == 2
    assert "does not exist" in capsys.readouterr().err


def test_the_gap_options_show_the_librarys_defaults(capsys):
    from planners.programs import RasterPattern

    with pytest.raises(SystemExit):
        main(["finish", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert f"the contact diameter, {RasterPattern().gap_size:g} m)" in text
    assert "--fill-gaps" in text


@pytest.mark.parametrize(("extra", "finished_over"), [
    ([], False),  # 23 mm: wider than the contact diameter, a hole
    (["--gap-size", "0.03"], True),
    (["--fill-gaps"], True),
])
def test_the_gap_options_reach_the_raster(tmp_path, monkeypatch, extra, finished_over):
    """``--gap-size`` and ``--fill-gaps`` are the pattern's ``gap_size_m`` and ``fill_gaps``:
    the scan with a 23 mm unmeasured spot (``tests/test_raster_regions.py``) gets a raster
    that keeps it as a hole, or one that finishes over it. The program only: the pipeline
    stops where the plan would start."""
    from parts_sources import noisy_scan

    import baselines.finishing
    from planners.parts import SaddlePanel
    from planners.programs import raster_path

    scan = tmp_path / "scan.xyz"
    part = SaddlePanel(width_m=0.2, length_m=0.24)
    np.savetxt(scan, noisy_scan(part, np.random.default_rng(1), hole=(0.02, -0.01, 0.014)))
    seen = {}

    def program_only(robot, workpiece, settings, **kwargs):
        seen["settings"] = settings
        seen["raster"] = raster_path(workpiece, settings.raster)
        raise ValueError("stopped before the plan")

    monkeypatch.setattr(baselines.finishing, "finish_part", program_only)
    out = tmp_path / "run"
    code = main(["finish", "--workpiece", str(scan), "--out", str(out), *extra])
    assert code == 2 and not out.exists()
    pattern = seen["settings"].raster
    assert pattern.fill_gaps == ("--fill-gaps" in extra)
    assert pattern.gap_size_m == (0.03 if "--gap-size" in extra else None)
    (gap,) = seen["raster"].gaps
    assert gap.diameter_m > pattern.contact_spot_radius_m * 2
    assert gap.finished_over == finished_over
    assert seen["raster"].filled_gaps == ((gap,) if finished_over else ())


@pytest.mark.slow
def test_small_raster_on_the_blade_end_to_end(tmp_path):
    out = tmp_path / "run"
    summary_file = tmp_path / "summary.json"
    code = main(["finish", "--robot", "ur10", "--workpiece", "blade", "--placement", "0.85",
                 "0", "0.05", "--margin", "0.108", "--waypoint-spacing", "0.1",
                 "--intervals-per-stage", "4", "--out", str(out), "--json", str(summary_file)])
    assert code == 0
    summary = json.loads(summary_file.read_text())
    for key in SUMMARY_KEYS:
        assert key in summary
    assert summary["n_passes"] >= 3
    assert summary["plan_solver"] in ("pieces", "single") and summary["plan_pieces"] >= 1
    assert summary["plan_faster_pieces"] == ("slowed" if summary["plan_solver"] == "pieces"
                                             else None)
    assert summary["completion_rate"] == 1.0
    assert 0.0 < summary["turn_time_s"] < summary["duration_s"]
    q = np.load(out / "waypoints.npy")
    assert q.shape == (summary["n_waypoints"], 6)
    with np.load(out / "rollout.npz") as r:
        assert r["pad_tip_world_m"].shape == (r["time_s"].size, 3)
        assert r["on_pass"].any() and not r["on_pass"].all()
        assert r["in_contact"].mean() > 0.9
    with np.load(out / "removal_map.npz") as m:
        assert m["depth_m"].shape == (m["y_m"].size, m["x_m"].size)
        assert np.all(np.diff(m["x_m"]) <= 1e-3 + 1e-12)
        assert m["region_mask"].any() and (m["depth_m"] > 0).any()
    with np.load(out / "plan.npz") as p:
        assert p["speed_constrained"].any() and not p["speed_constrained"].all()
    assert (out / "removal_map.png").stat().st_size > 10_000
    # the program the arm runs: 125 Hz rows from the first waypoint to the last
    rows = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    np.testing.assert_allclose(np.diff(rows[:, 0]), 1.0 / 125.0, rtol=1e-6)
    np.testing.assert_allclose(rows[0, 1:], q[0], atol=1e-9)
    np.testing.assert_allclose(rows[-1, 1:], q[-1], atol=1e-9)
    assert (out / "program.script").read_text().count("servoj(") == len(rows)
    # the env runs the saved program as its task
    import gymnasium as gym

    import surface_finish_env  # noqa: F401

    env = gym.make("SurfaceFinish-v1", robot="ur10", workpiece="blade",
                   task=str(out / "plan.npz"))
    assert env.unwrapped.task.path.length_m == pytest.approx(summary["path_length_m"])
    env.close()


@pytest.mark.slow
def test_the_pipeline_is_one_library_call(tmp_path):
    """``finish_part`` from Python: the same stages as the command, a result object whose
    summary describes its own arrays, and ``write_finish_outputs`` writes the command's files."""
    from baselines.finishing import FinishSettings, finish_part, write_finish_outputs
    from planners.parts import load_workpiece
    from planners.programs import RasterPattern
    from planners.robot import load_robot

    robot = load_robot("ur10")
    workpiece = load_workpiece("blade", (0.85, 0.0, 0.05), robot_name="ur10")
    settings = FinishSettings(raster=RasterPattern(margin_m=0.108, waypoint_spacing_m=0.1),
                              intervals_per_stage=4)
    lines = []
    result = finish_part(robot, workpiece, settings, progress=lines.append)
    assert [line[:5] for line in lines if line.startswith("[")] == [
        "[1/4]", "[2/4]", "[3/4]", "[4/4]"]
    assert result.summary["n_waypoints"] == len(result.waypoints_q)
    assert result.summary["speed_mps"] == result.trajectory.speed_mps
    assert result.summary["completion_rate"] == 1.0
    assert result.stage_on_pass.shape == (len(result.waypoints_q) - 1,)
    write_finish_outputs(result, tmp_path)
    assert {p.name for p in tmp_path.iterdir()} == {
        "waypoints.npy", "plan.npz", "plan.json", "trajectory.csv", "program.script",
        "rollout.npz", "removal_map.npz", "removal_map.png", "summary.json"}


def test_a_saved_plan_runs_again_without_planning(tmp_path):
    """``run_plan``: the reference run and removal map on a plan loaded from its file (the
    shipped blade plan, a weave: every stage on the pass), no planning; ``write_run_outputs``
    writes the run's files, the rollout with the env's joint positions at every step."""
    from baselines.finishing import run_plan, write_run_outputs
    from planners.parts import default_workpiece
    from planners.robot import load_robot
    from surface_finish_env.planned_task import PlannedTaskData, shipped_task_file

    robot = load_robot("ur10")
    data = PlannedTaskData.load(shipped_task_file("ur10"))
    q = data.waypoints_q
    run = run_plan(robot, default_workpiece("ur10"), data, q, np.ones(len(q) - 1, dtype=bool))
    assert run.metrics["termination_reason"] == "path_completed"
    assert run.metrics["completion_rate"] == 1.0 and run.removal_figures["coverage_fraction"] > 0
    write_run_outputs(tmp_path, default_workpiece("ur10"), run.rollout, run.removal,
                      {**run.metrics, **run.removal_figures}, title="replay")
    assert {p.name for p in tmp_path.iterdir()} == {
        "rollout.npz", "removal_map.npz", "removal_map.png", "summary.json"}
    with np.load(tmp_path / "rollout.npz") as r:
        joints = r["joint_position_rad"]
        assert joints.shape == (r["time_s"].size, robot.nq)
    # one control period from rest at the plan's first waypoint: within the velocity limits
    dt = float(np.diff(run.rollout["time_s"][:2])[0])
    assert np.all(np.abs(joints[0] - q[0]) <= robot.velocity_limits * dt)
    assert np.all((joints > robot.position_lower) & (joints < robot.position_upper))


@pytest.mark.parametrize("extra", [[], ["--faster-pieces", "replanned"]])
def test_the_faster_pieces_option_reaches_the_settings(tmp_path, monkeypatch, extra):
    """``--faster-pieces`` is ``FinishSettings.faster_pieces`` (default the library's), which
    ``_plan`` hands to ``plan_program_in_pieces``. The settings only: stopped before the plan."""
    import baselines.finishing
    from baselines.finishing import FinishSettings

    seen = {}

    def settings_only(robot, workpiece, settings, **kwargs):
        seen["settings"] = settings
        raise ValueError("stopped before the plan")

    monkeypatch.setattr(baselines.finishing, "finish_part", settings_only)
    code = main(["finish", "--workpiece", "blade", "--out", str(tmp_path / "run"), *extra])
    assert code == 2
    expected = extra[1] if extra else FinishSettings().faster_pieces
    assert seen["settings"].faster_pieces == expected
    with pytest.raises(ValueError, match="faster_pieces must be one of"):
        FinishSettings(faster_pieces="fastest")
