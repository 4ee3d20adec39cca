"""The NLP solution of ``plan_path_parameter`` as an ``OptimalTrajectory``."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from planners.trajectory import (
    OptimalTrajectory,
    SolverStats,
    distance_to_curve,
)
from planners.trajectory.path_parameter.layout import DT_REF_S
from planners.trajectory.path_parameter.ramp import joint_motion, time_law

# output grid intervals per time-law interval of a ramp: its q(t) = Q(σ(t)) is smooth, and
# eq. 12 between output grid points reproduces it to O(h⁵) (a jump of that size at each)
_RAMP_SUBDIVISION = 12
_DENSE = 10  # dense samples per interval of the curvature and tube figures
_CURVATURE_MIN_SPEED = 0.05  # curvature skips samples slower than this share of v_d


def unpack_trajectory(problem, x: np.ndarray, v_ref: float, status: str, iterations: int,
                      solve_s: float, build_s: float, n_constraints: int,
                      solves: int = 1) -> OptimalTrajectory:
    """``problem`` (the planner's ``_Problem``) and its solution ``x`` (``v_ref`` [m/s] the
    unit speed of τ): the ramps' grids in time (q = Q(σ), q̇ = Q' σ̇, q̈ = Q' σ̈ + Q'' σ̇²;
    the last ramp's own time reversed) and the interior knots at t = t_1 + (s − s_1) / v_d,
    q̇ = q_τ / u, q̈ = q_ττ / u² (u = v_ref / v_d)."""
    layout, dyn, n = problem.layout, problem.dyn, problem.robot.nq
    u = float(x[layout.u])
    w = u / v_ref  # 1 / v_d [s/m]
    dt = DT_REF_S * x[layout.ramp_dt] / _RAMP_SUBDIVISION
    grid0, mid0 = _ramp_states(x, layout, 0)
    grid1, mid1 = (z[:, ::-1] for z in _ramp_states(x, layout, 1))
    q, qs, qss = x[layout.knot_q], x[layout.knot_qs], x[layout.knot_qss]
    h = layout.knot_h / v_ref  # knot intervals in τ = s / v_ref [s]
    qm = 0.5 * (q[:, :-1] + q[:, 1:]) + h * (qs[:, :-1] - qs[:, 1:]) / 8.0
    dm = 0.5 * (qs[:, :-1] + qs[:, 1:]) - h * (qss[:, 1:] - qss[:, :-1]) / 8.0
    am = 0.5 * (qss[:, :-1] + qss[:, 1:])
    interior = np.vstack([q, qs / u, qss / u**2])  # q̇ = q_τ / u, q̈ = q_ττ / u²
    interior_mid = np.vstack([qm, dm / u, am / u**2])
    z_grid = np.hstack([grid0[:, :-1], interior, grid1[:, 1:]]).T  # (K, 3n)
    z_mid = np.hstack([mid0, interior_mid, mid1]).T
    m = problem.options.ramp_intervals * _RAMP_SUBDIVISION
    t_ramp0 = dt[0] * np.arange(m)
    t_interior = m * dt[0] + (layout.knot_s - layout.knot_s[0]) * w
    t_ramp1 = t_interior[-1] + dt[1] * np.arange(1, m + 1)
    t_grid = np.concatenate([t_ramp0, t_interior, t_ramp1])
    n_int = layout.waypoint_knot.size - 1
    intervals = np.concatenate([[m], np.full(n_int, problem.options.intervals_per_stage), [m]])
    stage_dt = np.concatenate([[dt[0]], problem.stage_lengths_m[1:-1] * w
                               / problem.options.intervals_per_stage, [dt[1]]])
    waypoint_index = np.concatenate([[0], np.cumsum(intervals)])
    constrained = np.zeros(t_grid.size, dtype=bool)
    constrained[waypoint_index[1]:waypoint_index[-2] + 1] = True

    def torques(z):
        return np.asarray(dyn.rnea.map(z.shape[0])(z[:, :n].T, z[:, n:2 * n].T,
                                                   z[:, 2 * n:].T)).T

    speed = np.linalg.norm(np.asarray(dyn.tcp.map(t_grid.size)(z_grid[:, :n].T,
                                                               z_grid[:, n:2 * n].T)[2]), axis=0)
    stats = SolverStats(status, True, iterations, solve_s, build_s, layout.n_variables,
                        n_constraints, solves)
    traj = OptimalTrajectory(
        speed_mps=1.0 / w, stage_dt_s=stage_dt, intervals_per_stage=intervals, t_grid=t_grid,
        q_grid=z_grid[:, :n], qd_grid=z_grid[:, n:2 * n], qdd_grid=z_grid[:, 2 * n:],
        tau_grid=torques(z_grid), q_mid=z_mid[:, :n], qd_mid=z_mid[:, n:2 * n],
        qdd_mid=z_mid[:, 2 * n:], tau_mid=torques(z_mid), waypoint_index=waypoint_index,
        speed_constrained=constrained, tcp_speed_grid_mps=speed, max_path_deviation_m=np.nan,
        stats=stats)
    deviation, kappa = _dense_figures(dyn, traj, problem.curve)
    return replace(traj, max_path_deviation_m=deviation, max_path_curvature_per_m=kappa)


def _ramp_states(x: np.ndarray, layout, ramp: int) -> tuple[np.ndarray, np.ndarray]:
    """(3n, m S + 1) and (3n, m S): q, q̇, q̈ of ramp ``ramp`` at the grid points and
    midpoints of its time-law grid (m intervals) divided by S = ``_RAMP_SUBDIVISION``, in its
    own time from rest (the last ramp's q̇ negated: its own time runs against the
    trajectory's): samples of q(t) = Q(σ(t)) and its exact derivatives."""
    grid = x[layout.ramp_grid[ramp]]
    h = DT_REF_S * x[layout.ramp_dt[ramp]]
    frac = np.arange(2 * _RAMP_SUBDIVISION) / (2 * _RAMP_SUBDIVISION)  # grid, mid, grid, …
    law = [np.vstack(time_law(grid[:, k], grid[:, k + 1], h, frac))
           for k in range(grid.shape[1] - 1)]
    law.append(grid[:, -1:])
    law = np.hstack(law)  # (3, 2 m S + 1): σ, σ̇, σ̈
    q, qd, qdd = joint_motion(x[layout.ramp_control[ramp]], *law)
    z = np.vstack([q, qd if ramp == 0 else -qd, qdd])
    return z[:, ::2], z[:, 1::2]


def _dense_figures(dyn, traj: OptimalTrajectory, curve) -> tuple[float, float]:
    """Largest distance from the waypoint curve [m] and TCP path curvature [1/m] on
    ``_DENSE`` samples per interval of eq. 12 (curvature where the speed is ≥ 5 % of v_d)."""
    t = traj.dense_times(_DENSE)
    s = traj.sample(t)
    m = t.size
    p, _, v = dyn.tcp.map(m)(s.q.T, s.qd.T)
    a = np.asarray(dyn.tcp_acceleration.map(m)(s.q.T, s.qd.T, s.qdd.T)).T
    p, v = np.asarray(p).T, np.asarray(v).T
    speed = np.linalg.norm(v, axis=1)
    fast = speed >= _CURVATURE_MIN_SPEED * traj.speed_mps
    kappa = np.linalg.norm(np.cross(v[fast], a[fast]), axis=1) / speed[fast] ** 3
    return (float(np.max(distance_to_curve(curve, p))),
            float(kappa.max()) if kappa.size else 0.0)
