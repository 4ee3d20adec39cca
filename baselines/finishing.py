"""The finishing pipeline in one call: part → program → plan → run → removal map.

``finish_part(robot, workpiece, settings)`` builds the program (a raster over the part's region
or the paper's weave, ``planners.programs``), plans it (v_d on the passes, the turns free below
it; in pieces split at the turns, ``planners.trajectory.pieces``), runs the reference controller
in the env on the plan's task and accumulates the Preston removal map
(``surface_finish_env.removal``); it returns a ``FinishResult``. ``write_finish_outputs(result,
folder)`` writes the files ``surface-finish finish`` leaves in ``--out`` (its module docstring
lists them), which is argument parsing and printing around these two calls.

``run_plan`` is the last two steps alone: the run and its removal map on a plan made before
(``PlannedTaskData.load`` of finish's ``plan.npz``), with no planning; ``write_run_outputs``
writes that run's files.
"""

from __future__ import annotations

import concurrent.futures
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from planners.errors import PlanningError
from planners.parts import Workpiece
from planners.programs import (
    DEFAULT_WAYPOINT_COUNT,
    RasterPattern,
    raster_waypoints,
    weave_waypoints,
)
from planners.robot import RobotModel
from planners.trajectory import OptimalTrajectory
from planners.trajectory.pieces import FASTER_PIECES

PATTERNS = ("raster", "weave")
SOLVERS = ("pieces", "single")


@dataclass(frozen=True)
class FinishSettings:
    """How to finish a part (the ``finish`` command's options, SI units)."""

    pattern: str = "raster"  # one of PATTERNS
    raster: RasterPattern = field(default_factory=RasterPattern)  # with pattern "raster"
    weave_count: int = DEFAULT_WAYPOINT_COUNT  # waypoints of the weave
    # collocation intervals per stage n_p: 4, as every whole-part plan of docs/finishing.md (at
    # 6 the blade's first piece did not converge from the spline guess)
    intervals_per_stage: int = 4
    torque_fraction: float = 0.7  # usable share of the URDF effort limits
    solver: str = "pieces"  # one of SOLVERS: split at the turns, or one problem
    workers: int = 2  # pieces planned side by side in local processes
    faster_pieces: str = "slowed"  # one of pieces.FASTER_PIECES: slowed down, or planned again

    def __post_init__(self) -> None:
        if self.pattern not in PATTERNS:
            raise ValueError(f"pattern must be one of {PATTERNS}, got {self.pattern!r}")
        if self.solver not in SOLVERS:
            raise ValueError(f"solver must be one of {SOLVERS}, got {self.solver!r}")
        if self.faster_pieces not in FASTER_PIECES:
            raise ValueError(f"faster_pieces must be one of {FASTER_PIECES}, got "
                             f"{self.faster_pieces!r}")
        if not isinstance(self.raster, RasterPattern):
            raise ValueError(f"raster must be a RasterPattern, got {self.raster!r}")
        for name, least in (("weave_count", 2), ("intervals_per_stage", 1), ("workers", 1)):
            value = getattr(self, name)
            if not isinstance(value, (int, np.integer)) or value < least:
                raise ValueError(f"{name} must be an int >= {least}, got {value!r}")
        if not 0.0 < self.torque_fraction <= 1.0:
            raise ValueError(f"torque_fraction must be in (0, 1], got {self.torque_fraction}")


@dataclass(frozen=True)
class FinishResult:
    """What a finishing run produced (world frame, SI)."""

    robot: RobotModel
    workpiece: Workpiece
    settings: FinishSettings
    waypoints_q: np.ndarray  # (N+1, 6) [rad]
    stage_on_pass: np.ndarray  # (N,) bool: the stage lies on a pass (v_d), else a turn
    n_passes: int
    step_over_m: float  # nan for the weave
    trajectory: OptimalTrajectory
    plan_solver: str  # "pieces" or "single": how the plan was made
    plan_pieces: int
    rollout: dict[str, np.ndarray]  # per env step: time_s, pad_tip_world_m, in_contact, ...
    removal: Any  # surface_finish_env.removal.RemovalMap
    removal_model: Any  # surface_finish_env.removal.RemovalModel
    planned_task: Any  # surface_finish_env.planned_task.PlannedTaskData: the run's task
    summary: dict[str, Any]  # flat keys: summary.json


@dataclass(frozen=True)
class PlanRun:
    """The reference controller's run on a plan's task and its removal map (world frame, SI)."""

    rollout: dict[str, np.ndarray]  # per env step: time_s, pad_tip_world_m, in_contact, ...
    removal: Any  # surface_finish_env.removal.RemovalMap
    removal_model: Any  # surface_finish_env.removal.RemovalModel
    path_length_m: float  # of the env's path
    run_wall_s: float  # wall time of the run in the env [s]
    metrics: dict[str, Any]  # summary.json's run keys: completion_rate, termination_reason, ...
    removal_figures: dict[str, Any]  # summary.json's removal keys: coverage_fraction, ...


def finish_part(robot: RobotModel, workpiece: Workpiece,
                settings: FinishSettings | None = None, *,
                executor: concurrent.futures.Executor | None = None,
                progress: Callable[[str], None] | None = None) -> FinishResult:
    """Program → plan → reference run → removal map on ``workpiece`` (module docstring).

    ``executor``: where the pieces are planned (e.g. ``baselines.ray_cluster.RayTaskExecutor``;
    ``None``: ``settings.workers`` local processes). ``progress`` receives a line per phase
    and per planned piece or solver second.

    Raises:
        RasterError, UnreachableWaypointError: the program cannot be built or reached.
        PlanningError: the plan failed (named, with the solver's status).
    """
    settings = FinishSettings() if settings is None else settings
    say = progress or (lambda line: None)
    t_start = time.perf_counter()
    say(f"[1/4] {settings.pattern} program on {workpiece.name} ...")
    q, on_pass, n_passes, step_over = _program(robot, workpiece, settings)
    say(f"      {len(q)} waypoints, {n_passes} passes, {int(on_pass.sum())} pass stages of "
        f"{len(q) - 1}")
    t_plan = time.perf_counter()
    trajectory, solver, n_pieces = _plan(robot, q, on_pass, settings, executor, say)
    plan_wall = time.perf_counter() - t_plan
    turn_time = float(np.diff(trajectory.t_grid[trajectory.waypoint_index])[~on_pass].sum())
    say(f"      v_d = {trajectory.speed_mps:.4f} m/s on the passes, T = "
        f"{trajectory.duration_s:.2f} s (turns {turn_time:.2f} s), "
        f"{trajectory.stats.iterations} iterations, {plan_wall:.1f} s")
    say("[3/4] reference controller in the env ...")
    task_data = _planned_task_data(robot, trajectory, q, settings.torque_fraction)
    run = run_plan(robot, workpiece, task_data, q, on_pass, settings, progress=say)
    model = run.removal_model
    summary = {
        "n_waypoints": int(len(q)), "n_passes": int(n_passes), "step_over_m": step_over,
        "path_length_m": run.path_length_m,
        "speed_mps": float(trajectory.speed_mps), "duration_s": float(trajectory.duration_s),
        "turn_time_s": turn_time, "plan_wall_s": plan_wall, "plan_solver": solver,
        "plan_pieces": n_pieces,
        "plan_faster_pieces": settings.faster_pieces if solver == "pieces" else None,
        "run_wall_s": run.run_wall_s,
        "total_wall_s": time.perf_counter() - t_start, **run.metrics, **run.removal_figures,
        "preston_coefficient": model.preston_coefficient_m2_per_N,
        "pressure_distribution": model.pressure, "pattern": settings.pattern,
        "workpiece": workpiece.name, "robot": robot.name,
    }
    return FinishResult(robot, workpiece, settings, q, on_pass, int(n_passes), step_over,
                        trajectory, solver, n_pieces, run.rollout, run.removal, model,
                        task_data, summary)


def run_plan(robot: RobotModel, workpiece: Workpiece, task_data: Any, q: np.ndarray,
             on_pass: np.ndarray, settings: FinishSettings | None = None, *,
             progress: Callable[[str], None] | None = None) -> PlanRun:
    """The reference controller in the env on a plan's task and the run's removal map, the
    last two steps of ``finish_part`` without its planning.

    ``task_data``: the plan's ``PlannedTaskData`` (``finish_part``'s, or
    ``PlannedTaskData.load`` of finish's ``plan.npz``); ``q`` (N+1, 6) [rad] and ``on_pass``
    (N,): the program's waypoints and pass flags (finish's ``waypoints.npy``, and its program's
    ``stage_on_pass()``); ``settings``: its margin for the removal map.
    """
    settings = FinishSettings() if settings is None else settings
    say = progress or (lambda line: None)
    t_run = time.perf_counter()
    rollout, env, metrics = _rollout(robot, task_data.task(workpiece=workpiece), q, on_pass)
    run_wall = time.perf_counter() - t_run
    say("[4/4] removal map ...")
    removal, model, removal_figures = _removal(env, workpiece, rollout, settings)
    return PlanRun(rollout, removal, model, float(env.task.path.length_m), run_wall, metrics,
                   removal_figures)


def _program(robot: RobotModel, workpiece: Workpiece, settings: FinishSettings):
    """The joint waypoints, the pass flag of each stage, the pass count and the step-over."""
    if settings.pattern == "raster":
        program = raster_waypoints(robot, workpiece, settings.raster)
        return (program.q, program.raster.stage_on_pass(), program.raster.n_passes,
                program.raster.step_over_m)
    weave = weave_waypoints(robot, settings.weave_count, workpiece)
    return weave.q, np.ones(len(weave.q) - 1, dtype=bool), 1, float("nan")


def _plan(robot: RobotModel, q: np.ndarray, on_pass: np.ndarray, settings: FinishSettings,
          executor: concurrent.futures.Executor | None, say: Callable[[str], None]
          ) -> tuple[OptimalTrajectory, str, int]:
    """The plan in pieces (falling back to one problem where that fails) or as one problem."""
    from planners.trajectory.collocation import nlp_variable_count, plan_time_optimal
    from planners.trajectory.pieces import plan_program_in_pieces, split_at_turns

    n_var = nlp_variable_count(robot.nq, len(q) - 1, settings.intervals_per_stage)
    options = dict(intervals_per_stage=settings.intervals_per_stage,
                   torque_fraction=settings.torque_fraction)
    pieces = split_at_turns(on_pass)
    if settings.solver == "pieces" and pieces.n_pieces >= 2:
        where = (f"{settings.workers} at a time" if executor is None
                 else f"on {type(executor).__name__}")
        say(f"[2/4] time-optimal plan in {pieces.n_pieces} pieces (split at the turns): "
            f"{len(q) - 1} stages x {settings.intervals_per_stage} intervals, {n_var} "
            f"variables in all, {where} ...")
        try:
            trajectory = plan_program_in_pieces(
                robot, q, on_pass, workers=settings.workers, executor=executor,
                pieces=pieces, faster_pieces=settings.faster_pieces,
                progress=lambda line: say(f"      {line}"), **options)
            return trajectory, "pieces", pieces.n_pieces
        except PlanningError as exc:
            say(f"      warning: planning in pieces failed ({exc}); planning the program as "
                "one problem")
    elif settings.solver == "pieces":
        say("      the program has no turn to split it at: planned as one problem")
    say(f"[2/4] time-optimal plan: {len(q) - 1} stages x {settings.intervals_per_stage} "
        f"intervals, {n_var} variables ...")
    trajectory = plan_time_optimal(robot, q, constant_speed_stages=on_pass,
                                   progress=lambda line: say(f"      {line}"), **options)
    return trajectory, "single", 1


def _planned_task_data(robot: RobotModel, trajectory: OptimalTrajectory, q: np.ndarray,
                       torque_fraction: float):
    from surface_finish_env.planned_task import PlannedTaskData

    points, axes = trajectory.cartesian_samples(robot)
    # planned with eq. 7 only: the env follows the waypoint curve (curvature_bounded False)
    return PlannedTaskData(robot.name, trajectory.speed_mps, points, axes, q,
                           trajectory.duration_s, torque_fraction,
                           trajectory.max_path_deviation_m, False)


def _rollout(robot: RobotModel, task: Any, q: np.ndarray, on_pass: np.ndarray):
    """The reference controller on the plan's task: per-step records, the env, and the
    tracking metrics on the passes (in contact, the ramping end stages excluded)."""
    from baselines.policies import reference_policy
    from surface_finish_env.env import SurfaceFinishEnv

    env = SurfaceFinishEnv(robot=robot.name, task=task)
    policy = reference_policy(env)
    obs, info = env.reset(seed=0)
    start_tip = np.asarray(info["pad_tip_world_m"], dtype=float).copy()
    keys = ("time_s", "normal_force_N", "filtered_normal_force_N", "in_contact",
            "path_error_m", "progress")
    rec: dict[str, list] = {k: [] for k in (*keys, "pad_tip_world_m", "joint_position_rad")}
    state, first = None, np.ones(1, dtype=bool)
    while True:
        action, state = policy.predict(obs, state=state, episode_start=first)
        first = np.zeros(1, dtype=bool)
        obs, _, terminated, truncated, info = env.step(action)
        for k in keys:
            rec[k].append(info[k])
        rec["pad_tip_world_m"].append(np.asarray(info["pad_tip_world_m"], dtype=float).copy())
        rec["joint_position_rad"].append(env.data.qpos[:robot.nq].copy())
        if terminated or truncated:
            break
    out = {k: np.asarray(v) for k, v in rec.items()}
    # arc length of the waypoints along the path: chord sums scaled to the path's length
    chords = np.linalg.norm(np.diff(np.array([robot.tcp_pose(qi).translation for qi in q]),
                                    axis=0), axis=1)
    s_wp = np.concatenate([[0.0], np.cumsum(chords)]) * env.task.path.length_m / chords.sum()
    stage = np.clip(np.searchsorted(s_wp, out["progress"] * env.task.path.length_m,
                                    side="right") - 1, 0, len(on_pass) - 1)
    out["on_pass"] = on_pass[stage]
    out["start_tip_world_m"] = start_tip
    steady = out["on_pass"] & out["in_contact"].astype(bool) & (stage > 0) & (
        stage < len(on_pass) - 1)
    return out, env, _tracking_metrics(out, steady, info, env.force_target_N)


def _tracking_metrics(out: dict[str, np.ndarray], steady: np.ndarray, info: dict,
                      force_target_N: float) -> dict[str, Any]:
    def rms(x):
        return float(np.sqrt(np.mean(np.square(x)))) if x.size else float("nan")

    on_pass = out["on_pass"]
    return {
        "completion_rate": float(bool(info.get("is_success"))),
        "termination_reason": info["termination_reason"],
        "finished_fraction": float(info["finished_fraction"]),
        "force_rmse_N": rms(out["filtered_normal_force_N"][steady] - force_target_N),
        "force_rmse_raw_N": rms(out["normal_force_N"][steady] - force_target_N),
        "path_rmse_m": rms(out["path_error_m"][steady]),
        "path_max_on_passes_m": float(out["path_error_m"][steady].max()) if steady.any()
        else float("nan"),
        "contact_fraction_on_passes": float(out["in_contact"][on_pass].mean())
        if on_pass.any() else float("nan"),
        "sim_time_s": float(out["time_s"][-1]),
    }


def _removal(env, workpiece: Workpiece, rollout: dict[str, np.ndarray],
             settings: FinishSettings):
    """The Preston removal map of the run, its model and its figures."""
    from surface_finish_env.removal import (
        RemovalMap,
        RemovalModel,
        accumulate_removal,
        removal_metrics,
    )

    contact = env.config.contact
    model = RemovalModel(contact_spot_radius_m=contact.contact_spot_radius_m,
                         spindle_speed_rad_s=contact.spindle_speed_rad_s)
    margin = settings.raster.margin_m if settings.pattern == "raster" else 0.0
    removal = RemovalMap.over(workpiece, model, margin_m=margin)
    tips = np.vstack([rollout["start_tip_world_m"][None], rollout["pad_tip_world_m"]])
    accumulate_removal(removal, workpiece, tips, rollout["normal_force_N"],
                       rollout["in_contact"], env.dt)
    figures = removal_metrics(removal)
    first = ("coverage_fraction", "removal_depth_mean_m", "removal_depth_cov",
             "removed_volume_m3")
    return removal, model, {**{k: figures[k] for k in first},
                            **{k: v for k, v in figures.items() if k not in first}}


def write_finish_outputs(result: FinishResult, folder: str | Path) -> None:
    """The files of ``surface-finish finish`` (its module docstring) into ``folder``, each
    written atomically."""
    from baselines.files import write_npy
    from baselines.robot_program import write_robot_program

    out = Path(folder)
    robot, traj, q = result.robot, result.trajectory, result.waypoints_q
    write_npy(out / "waypoints.npy", q)
    _write_plan(out, result)
    write_robot_program(out, traj, robot.name, result.workpiece.name)
    write_run_outputs(out, result.workpiece, result.rollout, result.removal, result.summary,
                      title=f"{result.workpiece.name}: {result.settings.pattern}, "
                            f"{result.n_passes} passes, v_d {traj.speed_mps:.3f} m/s")


def write_run_outputs(folder: str | Path, workpiece: Workpiece, rollout: dict[str, np.ndarray],
                      removal: Any, summary: dict[str, Any], title: str) -> None:
    """A run's files of ``surface-finish finish`` into ``folder``, each written atomically:
    ``rollout.npz``, ``removal_map.npz``, ``removal_map.png`` (titled ``title``) and
    ``summary.json``."""
    from baselines.files import write_json, write_npz
    from baselines.plots import removal_figure

    out = Path(folder)
    write_npz(out / "rollout.npz", **{k: v for k, v in rollout.items() if k != "path_error_m"})
    write_npz(out / "removal_map.npz", x_m=removal.x_m, y_m=removal.y_m, depth_m=removal.depth_m,
              region_mask=removal.region_mask, margin_mask=removal.margin_mask,
              cell_area_m2=removal.cell_area_m2)
    tips = np.vstack([rollout["start_tip_world_m"][None], rollout["pad_tip_world_m"]])
    removal_figure(removal, workpiece, str(out / "removal_map.png"), workpiece.to_local(tips),
                   title=title)
    write_json(out / "summary.json", summary)


def _write_plan(out: Path, result: FinishResult) -> None:
    """plan.npz: ``surface-finish plan``'s keys and ``PlannedTaskData``'s (the env's task),
    and plan.json."""
    from baselines.files import write_json, write_npz
    from baselines.robot_program import plan_file_arrays

    robot, traj, data = result.robot, result.trajectory, result.planned_task
    torque_fraction = result.settings.torque_fraction
    write_npz(
        out / "plan.npz", **plan_file_arrays(traj, traj.cartesian_path(robot), robot.name),
        trajectory_points_world=data.trajectory_points_world,
        trajectory_axes_world=data.trajectory_axes_world, waypoints_q=result.waypoints_q,
        duration_s=traj.duration_s, torque_fraction=torque_fraction,
        max_path_deviation_m=traj.max_path_deviation_m,
        curvature_bounded=data.curvature_bounded)
    write_json(out / "plan.json", {
        "success": traj.stats.success, "solver_status": traj.stats.status,
        "iterations": traj.stats.iterations, "solves": traj.stats.solves,
        "speed_mps": traj.speed_mps, "duration_s": traj.duration_s,
        "solve_time_s": traj.stats.solve_time_s, "build_time_s": traj.stats.build_time_s,
        "n_variables": traj.stats.n_variables, "n_constraints": traj.stats.n_constraints,
        "torque_fraction": torque_fraction, "max_path_deviation_m": traj.max_path_deviation_m,
        "robot": robot.name, "n_waypoints": int(traj.waypoint_index.size),
        "speed_constrained_points": int(traj.speed_constrained.sum())})
