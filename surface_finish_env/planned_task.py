"""The default task: the paper's planned path on the blade, shipped as package data.

waypoints (``planners.programs.weave_waypoints``) → time-optimal trajectory (``planners``, with
the stage length of eq. 7, and for the shipped plans the path curvature bounded) →
Cartesian path at v_d (Algorithm 1 on the trajectory's dense samples). Planning takes seconds,
so the result ships in
``surface_finish_env/data/<robot>_planned_task.npz``, written by
``scripts/regenerate_planned_tasks.py``; ``tests/test_planned_task.py`` checks that it
matches a fresh plan.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from planners.cartesian_path import ArcLengthPath, rest_end_reversals
from planners.parts import Workpiece, default_workpiece
from planners.programs import DEFAULT_WAYPOINT_COUNT, weave_waypoints
from planners.robot import RobotModel, load_robot
from surface_finish_env.task import FinishingTask, waypoint_curve_path

DEFAULT_TORQUE_FRACTION = 0.7


PATH_SOURCES = ("waypoint-curve", "trajectory")


@dataclass(frozen=True)
class PlannedTaskData:
    """What the env needs from a plan (world frame, SI).

    Two path geometries, both at the optimizer's v_d:

    - ``"trajectory"`` (``task="planned"`` on the shipped plans): Algorithm 1 on the paper's
      dense FK samples of the optimal trajectory (eq. 12), the paper's construction. The
      shipped plans bound its curvature (``shipped_planner_options``: ≤ 11.4 1/m on the UR10
      blade, whose waypoint curve has 6.2 1/m); planned with eq. 7 only it wiggles (up to
      ~40 1/m inside the 1 mm tube; docs/paper.md §2), and a reversal at a rest end is cut
      (``planners.cartesian_path.rest_end_reversals``).
    - ``"waypoint-curve"`` (``task="planned-waypoint-curve"``): Algorithm 1 on the TCP poses of the
      joint waypoints, which the optimal trajectory passes exactly; it is the curve the
      planner's path tolerance refers to (the optimal path stays within ``path_tolerance_m``
      = 1 mm of it).

    ``curvature_bounded``: the plan was made with a ``CurvatureBound``. The default path
    (``task(None)``) is then the optimizer's own, else the waypoint curve: on a plan without
    the bound (a part planned on the fly, ``surface-finish finish``) the wiggles inside the
    tube cost force accuracy (measured on a blade raster: docs/planner.md, "Figures formerly
    in the code").
    """

    robot: str
    speed_mps: float  # v_d
    trajectory_points_world: np.ndarray  # (M, 3) FK of the dense trajectory samples [m]
    trajectory_axes_world: np.ndarray  # (M, 3) TCP z axes at those samples
    waypoints_q: np.ndarray  # (N, 6) [rad]
    duration_s: float  # of the optimal trajectory [s]
    torque_fraction: float
    max_path_deviation_m: float  # of the optimal path from the waypoint curve [m]
    curvature_bounded: bool = False  # planned with a CurvatureBound (the default path source)

    @property
    def default_path_source(self) -> str:
        """``"trajectory"`` where the plan bounds its path's curvature, else
        ``"waypoint-curve"``."""
        return "trajectory" if self.curvature_bounded else "waypoint-curve"

    def task(self, path_source: str | None = None,
             workpiece: Workpiece | None = None) -> FinishingTask:
        """The finishing task with the path from ``path_source`` (``PATH_SOURCES``; ``None``:
        ``default_path_source``) on
        ``workpiece`` (the part the plan was made for; default: the blade at the robot's
        default placement)."""
        path_source = self.default_path_source if path_source is None else path_source
        if path_source == "waypoint-curve":
            robot = load_robot(self.robot)
            poses = [robot.tcp_pose(q) for q in self.waypoints_q]
            points = np.array([T.translation for T in poses])
            axes = np.array([T.rotation[:, 2] for T in poses])
            path = waypoint_curve_path(points, axes, self.speed_mps)
        elif path_source == "trajectory":
            keep = rest_end_reversals(self.trajectory_points_world)  # no cusp at a rest end
            path = ArcLengthPath.from_points(self.trajectory_points_world[keep], self.speed_mps,
                                             tool_axes_world=self.trajectory_axes_world[keep])
        else:
            raise ValueError(f"unknown path_source {path_source!r}; valid: {list(PATH_SOURCES)}")
        workpiece = default_workpiece(self.robot) if workpiece is None else workpiece
        return FinishingTask(path, self.waypoints_q[0].copy(), workpiece, self.waypoints_q)

    def save(self, file: str | Path) -> None:
        np.savez_compressed(
            file, robot=self.robot, speed_mps=self.speed_mps,
            trajectory_points_world=self.trajectory_points_world,
            trajectory_axes_world=self.trajectory_axes_world, waypoints_q=self.waypoints_q,
            duration_s=self.duration_s, torque_fraction=self.torque_fraction,
            max_path_deviation_m=self.max_path_deviation_m,
            curvature_bounded=self.curvature_bounded)

    @classmethod
    def load(cls, file: str | Path) -> PlannedTaskData:
        with np.load(file) as d:
            return cls(str(d["robot"]), float(d["speed_mps"]), d["trajectory_points_world"],
                       d["trajectory_axes_world"], d["waypoints_q"], float(d["duration_s"]),
                       float(d["torque_fraction"]), float(d["max_path_deviation_m"]),
                       bool(d["curvature_bounded"]) if "curvature_bounded" in d else False)


def shipped_task_file(robot_name: str) -> Path:
    return Path(str(resources.files("surface_finish_env") / "data"
                    / f"{robot_name}_planned_task.npz"))


def planned_task(robot_name: str, path_source: str | None = None) -> FinishingTask:
    """The shipped planned task of ``robot_name`` (no planning at run time); ``path_source``
    ``None``: the plan's ``default_path_source`` (the optimizer's path: the shipped plans bound
    its curvature)."""
    file = shipped_task_file(robot_name)
    if not file.is_file():
        raise FileNotFoundError(
            f"no shipped plan for {robot_name!r} at {file}; run "
            "scripts/regenerate_planned_tasks.py")
    return PlannedTaskData.load(file).task(path_source)


def shipped_planner_options() -> dict:
    """``plan_time_optimal`` options of the shipped blade plans: the path curvature bounded
    (``CurvatureBound()``), so that the optimizer's own path is smooth at the part's scale."""
    from planners.trajectory.collocation import CurvatureBound

    return {"curvature_bound": CurvatureBound()}


def plan_weave_task(
    robot: RobotModel, workpiece: Workpiece | None = None, count: int = DEFAULT_WAYPOINT_COUNT,
    torque_fraction: float = DEFAULT_TORQUE_FRACTION, **planner_options,
):
    """Plan the weave on ``workpiece`` (default: the blade at the robot's default placement)
    from scratch with ``planner_options`` for ``plan_time_optimal`` (the shipped blade plans:
    ``shipped_planner_options()``; parts planned on the fly: eq. 7 only, as the curvature bound
    costs minutes there): (PlannedTaskData, OptimalTrajectory)."""
    from planners.trajectory.collocation import plan_time_optimal

    workpiece = default_workpiece(robot.name) if workpiece is None else workpiece
    waypoints = weave_waypoints(robot, count, workpiece)
    trajectory = plan_time_optimal(robot, waypoints.q, torque_fraction=torque_fraction,
                                   **planner_options)
    points, axes = trajectory.cartesian_samples(robot)
    data = PlannedTaskData(robot.name, trajectory.speed_mps, points, axes, waypoints.q,
                           trajectory.duration_s, torque_fraction,
                           trajectory.max_path_deviation_m,
                           planner_options.get("curvature_bound") is not None)
    return data, trajectory
