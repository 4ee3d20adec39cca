"""A solution moved onto other waypoints: a start for IPOPT (``plan_time_optimal``'s
``initial_trajectory``), not a feasible trajectory.

Neighbouring passes of a raster are near copies of each other, so a solution of one pass is a
start for the next close to its solution, with the multipliers of its solve. Two passes may
differ in their number of constant-speed stages (a dome's or a disc's passes grow and shrink
by a waypoint every few passes), so a solution is moved in two steps:

1. **Stages.** Each target stage takes the grid, Δt_p and multipliers of one source stage
   (``stage_map``): the free stages before and after the run of constant-speed stages as they
   are, the run's first and last stages from its two ends and, where the target's run is longer,
   a stage from its middle repeated (where it is shorter, stages of the middle dropped). On a
   constant-speed run every stage is a stage at v_d like its neighbours. q is carried on stage
   by stage (each stage keeps its own joint displacement), so it is continuous.
2. **Waypoints.** The joint difference Δ between the target's waypoints and the moved grid's
   waypoint nodes is interpolated in time by a cubic spline (zero rate at both ends) and added
   with its derivatives: q + Δ(t), q̇ + Δ̇(t), q̈ + Δ̈(t), so the collocation defects
   (eq. 3) stay near zero and the waypoints hold exactly (eq. 8); q̇ = q̈ = 0 at the two rest
   nodes (eq. 4).

The multipliers follow the variables: each constraint item (the rows of one grid point,
interval or stage, named by its anchor variable, ``nlp_blocks.ConstraintGroup.anchors``) takes
those of its source item, as does each bound multiplier (λ_x).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from scipy.interpolate import CubicSpline

from planners.errors import PlanningError
from planners.trajectory.collocation import variable_indices
from planners.trajectory.nlp_blocks import match_anchors
from planners.trajectory.result import OptimalTrajectory, SolverWarmStart


def stage_map(source_stages: np.ndarray, target_stages: np.ndarray) -> np.ndarray | None:
    """The source stage of each target stage (module docstring, 1.), from the two pieces'
    constant-speed flags (one bool per stage): the identity where the flags are equal; where
    both are free stages, one run of constant-speed stages, free stages, the target's free
    stages before the run (and after it) either as many as the source's or none (a raster's
    first and last pieces start and end on a pass), the free stages as they are and the run's
    ends kept and its middle repeated or dropped; ``None`` otherwise."""
    source, target = (np.asarray(f, dtype=bool) for f in (source_stages, target_stages))
    if np.array_equal(source, target):
        return np.arange(target.size)
    shape_source, shape_target = _head_run_tail(source), _head_run_tail(target)
    if shape_source is None or shape_target is None:
        return None
    (head, run_source, tail), (head_target, run_target, tail_target) = shape_source, shape_target
    if head_target not in (head, 0) or tail_target not in (tail, 0):
        return None
    front = min(run_source, run_target) // 2  # stages kept from the run's start
    back = min(run_source, run_target) - front  # and from its end
    run = [k if k < front else k - run_target + run_source if k >= run_target - back else front
           for k in range(run_target)]
    return np.concatenate([np.arange(head_target), head + np.asarray(run, dtype=int),
                           head + run_source + np.arange(tail_target)]).astype(int)


def _head_run_tail(flags: np.ndarray) -> tuple[int, int, int] | None:
    """(free stages before, constant-speed stages, free stages after) where ``flags`` is one
    run of constant-speed stages between free ones, else ``None``."""
    on = np.flatnonzero(flags)
    if on.size == 0 or on[-1] - on[0] + 1 != on.size:
        return None
    return int(on[0]), int(on.size), int(flags.size - on[-1] - 1)


def moved_onto(trajectory: OptimalTrajectory, stages: np.ndarray,
               waypoints_q: np.ndarray) -> OptimalTrajectory:
    """``trajectory`` (a solution of ``plan_time_optimal``, with its multipliers where it has
    them) moved onto ``waypoints_q`` (N+1, nq) [rad], target stage p taking source stage
    ``stages[p]`` (``stage_map``; module docstring). Times [s] are the source stages' Δt_p.

    Raises:
        PlanningError: ``stages`` not one source stage per target stage.
    """
    waypoints = np.asarray(waypoints_q, dtype=float)
    stages = np.asarray(stages, dtype=int)
    if stages.shape != (len(waypoints) - 1,) or stages.size == 0 \
            or stages.min() < 0 or stages.max() >= trajectory.n_stages:
        raise PlanningError(f"stages must name one of the {trajectory.n_stages} source stages "
                            f"for each of the {len(waypoints) - 1} target stages, got {stages}")
    n_p = trajectory.intervals_per_stage[stages]
    first = trajectory.waypoint_index[stages]  # the source grid index of each stage's start
    interval = np.concatenate([a + np.arange(m) for a, m in zip(first, n_p, strict=True)])
    last = trajectory.waypoint_index[stages[-1] + 1]
    node = np.concatenate([interval, [last]])  # target grid point -> source grid point
    stage_of_interval = np.repeat(np.arange(stages.size), n_p)

    # 1. stage by stage, each stage keeping its own joint displacement (q continuous)
    rise = (trajectory.q_grid[trajectory.waypoint_index[stages + 1]]
            - trajectory.q_grid[first])  # (N, nq) each target stage's displacement
    start = trajectory.q_grid[first[0]] + np.vstack([np.zeros((1, rise.shape[1])),
                                                      np.cumsum(rise, axis=0)])
    offset = start[:-1] - trajectory.q_grid[first]  # (N, nq) added to stage p's q
    q_grid = trajectory.q_grid[node] + np.vstack([offset[stage_of_interval], offset[-1:]])
    q_mid = trajectory.q_mid[interval] + offset[stage_of_interval]
    stage_dt = trajectory.stage_dt_s[stages]
    t_grid = np.concatenate([[0.0], np.cumsum(stage_dt[stage_of_interval])])
    waypoint_index = np.concatenate([[0], np.cumsum(n_p)])

    # 2. onto the waypoints: q + Δ(t) with its derivatives
    delta = CubicSpline(t_grid[waypoint_index], waypoints - q_grid[waypoint_index],
                        bc_type="clamped")
    t_mid = 0.5 * (t_grid[1:] + t_grid[:-1])
    qd_grid = trajectory.qd_grid[node] + delta(t_grid, 1)
    qdd_grid = trajectory.qdd_grid[node] + delta(t_grid, 2)
    qd_grid[[0, -1]] = qdd_grid[[0, -1]] = 0.0  # rest at both ends (eq. 4)
    q_grid = q_grid + delta(t_grid)
    q_grid[waypoint_index] = waypoints  # eq. 8, exactly
    warm = trajectory.warm_start
    return replace(
        trajectory, stage_dt_s=stage_dt, intervals_per_stage=n_p.copy(), t_grid=t_grid,
        q_grid=q_grid, qd_grid=qd_grid, qdd_grid=qdd_grid, tau_grid=trajectory.tau_grid[node],
        q_mid=q_mid + delta(t_mid), qd_mid=trajectory.qd_mid[interval] + delta(t_mid, 1),
        qdd_mid=trajectory.qdd_mid[interval] + delta(t_mid, 2),
        tau_mid=trajectory.tau_mid[interval], waypoint_index=waypoint_index,
        speed_constrained=trajectory.speed_constrained[node],
        tcp_speed_grid_mps=trajectory.tcp_speed_grid_mps[node],
        warm_start=None if warm is None else _moved_warm_start(
            warm, trajectory, stages, node, interval))


def _moved_warm_start(warm: SolverWarmStart, trajectory: OptimalTrajectory,
                      stages: np.ndarray, node: np.ndarray,
                      interval: np.ndarray) -> SolverWarmStart:
    """``warm`` in the moved problem's variables: every target variable takes its source
    variable's bound multiplier, every constraint item its source item's multipliers."""
    n_joints = trajectory.q_grid.shape[1]
    source = variable_indices(n_joints, trajectory.intervals_per_stage)
    target = variable_indices(n_joints, trajectory.intervals_per_stage[stages])
    source_of = np.empty(target[3] + 1, dtype=int)  # target variable -> source variable
    source_of[target[0]] = source[0][:, node]
    source_of[target[1]] = source[1][:, interval]
    source_of[target[2]] = source[2][stages]
    source_of[target[3]] = source[3]
    multipliers, anchors = {}, {}
    for name, old in warm.constraint_multipliers.items():
        old_anchors = warm.constraint_anchors[name]
        found, at = match_anchors(old_anchors, source_of)
        anchors[name] = np.flatnonzero(found)  # the target variables that anchor an item
        multipliers[name] = old.reshape(old_anchors.size, -1)[at].ravel()
    return SolverWarmStart(multipliers, anchors, warm.bound_multipliers[source_of],
                           warm.speed_band_intervals[interval],
                           warm.curvature_intervals[interval], warm.midpoint_torque)
