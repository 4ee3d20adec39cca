"""A plan as a program the arm runs: the 125 Hz joint CSV and the URScript program
(``baselines.robot_program``, ``surface-finish export``, ``finish``'s files)."""

import numpy as np
import pytest

from baselines.cli import main
from baselines.robot_program import (
    CSV_HEADER,
    PlanFileError,
    PlanFileTrajectory,
    joint_program_csv,
    sample_joint_program,
    urscript_program,
)
from planners.parts import default_workpiece
from planners.programs import weave_waypoints
from planners.robot import load_robot
from planners.trajectory.collocation import plan_time_optimal
from surface_finish_env.config import SetupConfig
from surface_finish_env.mjcf import SERVO_BANDWIDTH_RAD_S

PERIOD_S = 1.0 / SetupConfig().control_rate_hz


@pytest.fixture(scope="module")
def plan():
    robot = load_robot("ur5")
    waypoints = weave_waypoints(robot, 7, default_workpiece("ur5")).q
    return robot, waypoints, plan_time_optimal(robot, waypoints, intervals_per_stage=4)


def test_rows_at_the_control_period_from_rest_to_rest(plan):
    robot, waypoints, trajectory = plan
    program = sample_joint_program(trajectory, PERIOD_S)
    np.testing.assert_allclose(np.diff(program.time_s), PERIOD_S, rtol=1e-12)
    assert program.time_s[-1] >= trajectory.duration_s > program.time_s[-2]
    np.testing.assert_allclose(program.q_rad[0], waypoints[0], atol=1e-9)
    np.testing.assert_allclose(program.q_rad[-1], waypoints[-1], atol=1e-9)
    # a difference quotient is q̇ somewhere in its period (mean value theorem): within the
    # URDF limits wherever the plan's q̇ is
    speed = np.abs(program.joint_velocity_rad_s)
    assert np.all(speed <= robot.velocity_limits)
    # the rows are the plan's eq. 12 samples
    np.testing.assert_allclose(program.q_rad, trajectory.sample(program.time_s).q, atol=1e-12)


def test_csv_has_the_header_and_reads_back(plan, tmp_path):
    _, _, trajectory = plan
    program = sample_joint_program(trajectory, PERIOD_S)
    text = joint_program_csv(program)
    assert text.splitlines()[0] == CSV_HEADER
    rows = np.loadtxt(text.splitlines()[1:], delimiter=",")
    assert rows.shape == (program.time_s.size, 7)
    np.testing.assert_allclose(rows[:, 0], program.time_s, atol=1e-6)
    np.testing.assert_allclose(rows[:, 1:], program.q_rad, atol=1e-9)


def test_urscript_plays_every_row_with_servoj_in_force_mode(plan):
    _, waypoints, trajectory = plan
    program = sample_joint_program(trajectory, PERIOD_S)
    script = urscript_program(program, 10.0, name="test", robot="ur5")
    lines = [line.strip() for line in script.splitlines()]
    servo = [line for line in lines if line.startswith("servoj(")]
    assert len(servo) == program.time_s.size
    assert all(f"t={PERIOD_S:g}" in line for line in servo)
    first = np.array(lines[[i for i, line in enumerate(lines) if line.startswith("movej(")][0]]
                     .split("[")[1].split("]")[0].split(","), dtype=float)
    np.testing.assert_allclose(first, waypoints[0], atol=1e-9)
    assert any(line.startswith("force_mode(") and "[0, 0, 10, 0, 0, 0]" in line for line in lines)
    assert lines.index("end_force_mode()") > lines.index(servo[-1])
    assert lines[-1] == "surface_finish_program()" or lines[-2] == "surface_finish_program()"


def test_replayed_through_the_env_servo_it_stays_on_the_planned_path(plan):
    """The CSV's rows as the env's joint-velocity commands (Δq / T_c): the joints' position
    targets are the rows, and the critically damped servo (bandwidth ω) lags them by 2/ω in
    time, which keeps the tool on the planned path; what leaves the path is the next term,
    q̈/ω² per joint, through the arm's Jacobian (a reach below 1.5 m): with a factor 2 for
    the coupling the per-joint gains ignore."""
    from surface_finish_env.env import SurfaceFinishEnv
    from surface_finish_env.planned_task import PlannedTaskData

    robot, waypoints, trajectory = plan
    program = sample_joint_program(trajectory, PERIOD_S)
    points, axes = trajectory.cartesian_samples(robot, n_samples=4000)
    data = PlannedTaskData("ur5", trajectory.speed_mps, points, axes, waypoints,
                           trajectory.duration_s, 0.7, trajectory.max_path_deviation_m)
    env = SurfaceFinishEnv(robot="ur5", task=data.task())
    env.reset(seed=0)
    tcp = []
    for qd in program.joint_velocity_rad_s:
        env.step(qd / robot.velocity_limits)
        tcp.append(robot.tcp_pose(env.data.qpos[:6].copy()).translation)
    env.close()
    dense = np.array([robot.tcp_pose(q).translation
                      for q in trajectory.sample(np.linspace(0, trajectory.duration_s,
                                                             20000)).q])
    distance = np.array([np.min(np.linalg.norm(dense - p, axis=1)) for p in tcp])
    tolerance = 2.0 * 1.5 * robot.acceleration_limits.max() / SERVO_BANDWIDTH_RAD_S**2
    assert distance.max() <= tolerance, (distance.max(), tolerance)


def test_export_cli_writes_csv_and_urscript(plan, tmp_path, capsys):
    _, _, trajectory = plan
    plan_file = tmp_path / "plan.npz"
    np.savez(plan_file, t_grid=trajectory.t_grid, q_grid=trajectory.q_grid,
             qd_grid=trajectory.qd_grid, qdd_grid=trajectory.qdd_grid,
             qd_mid=trajectory.qd_mid, qdd_mid=trajectory.qdd_mid, robot="ur5",
             speed_mps=trajectory.speed_mps)
    assert main(["export", str(plan_file), "--out", str(tmp_path / "t.csv")]) == 0
    rows = np.loadtxt(tmp_path / "t.csv", delimiter=",", skiprows=1)
    np.testing.assert_allclose(rows[:, 1:],
                               sample_joint_program(trajectory, PERIOD_S).q_rad, atol=1e-9)
    assert main(["export", str(plan_file), "--format", "urscript",
                 "--out", str(tmp_path / "p.script")]) == 0
    assert "servoj(" in (tmp_path / "p.script").read_text()


def test_export_names_a_plan_without_midpoints_and_a_wrong_suffix(plan, tmp_path, capsys):
    _, _, trajectory = plan
    old = tmp_path / "old.npz"
    np.savez(old, t_grid=trajectory.t_grid, q_grid=trajectory.q_grid)
    with pytest.raises(PlanFileError, match="qd_grid"):
        PlanFileTrajectory.load(old)
    assert main(["export", str(old), "--out", str(tmp_path / "t.csv")]) == 2
    assert "lacks" in capsys.readouterr().err
    assert main(["export", str(old), "--format", "urscript",
                 "--out", str(tmp_path / "t.csv")]) == 2
    assert ".script" in capsys.readouterr().err
    assert not (tmp_path / "t.csv").exists()
