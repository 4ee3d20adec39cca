"""The optimal joint trajectory: result type, Hermite–Simpson interpolant (eq. 12), Cartesian path.

The grid (docs/paper.md §2) is the concatenation of the stages' uniform grids: stage p has
``n_p`` intervals of ``Δt_p``; the boundary node of two stages is shared, and waypoint p sits at
grid index ``waypoint_index[p]``. Inside interval k (τ = t − t_k, h = Δt) the state X = [q; q̇]
with F = Ẋ = [q̇; q̈] follows eq. 12:

    X(τ) = X_k + F_k τ + ½(−3F_k + 4F_{k+½} − F_{k+1}) τ²/h + ⅓(2F_k − 4F_{k+½} + 2F_{k+1}) τ³/h²

so q is a cubic built from q̇ at the node, midpoint and next node, q̇ a cubic built from q̈, and
q̈ = dq̇/dt the quadratic through q̈_k, q̈_{k+½}, q̈_{k+1}.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.spatial import cKDTree

from planners.cartesian_path import ArcLengthPath
from planners.errors import PlanningError
from planners.robot import RobotModel


@dataclass(frozen=True)
class SolverStats:
    """IPOPT outcome and problem size."""

    status: str  # IPOPT return status, e.g. "Solve_Succeeded"
    success: bool
    iterations: int
    solve_time_s: float  # wall time of the IPOPT calls [s]
    build_time_s: float  # wall time of the NLP construction (input checks, guess) [s]
    n_variables: int
    n_constraints: int  # of the last solve
    solves: int = 1  # 2: solved again with the midpoint torques bounded (iterations, times: sums)


@dataclass(frozen=True)
class SolverWarmStart:
    """What a solve leaves to a later solve of the same waypoints and grid (``plan_time_optimal``
    from ``initial_trajectory``): IPOPT's multipliers at the solution and the lazy rows its
    last round held (see ``planners.trajectory.collocation``)."""

    constraint_multipliers: dict[str, np.ndarray]  # λ_g of each constraint group, by name
    # each group's items' anchors (``nlp_blocks.ConstraintGroup.anchors``): the multipliers of
    # an item go to the item of a later problem with the same anchor
    constraint_anchors: dict[str, np.ndarray]
    bound_multipliers: np.ndarray  # λ_x, one per NLP variable
    speed_band_intervals: np.ndarray  # (K-1,) bool: speed band rows between the knots
    curvature_intervals: np.ndarray  # (K-1,) bool: path curvature rows
    midpoint_torque: bool  # torques bounded at the midpoints too


@dataclass(frozen=True)
class TrajectorySample:
    """Joint trajectory sampled at times ``t`` [s]: arrays (len(t), nq)."""

    t: np.ndarray  # [s]
    q: np.ndarray  # [rad]
    qd: np.ndarray  # [rad/s]
    qdd: np.ndarray  # [rad/s^2]


@dataclass(frozen=True)
class OptimalTrajectory:
    """Solution of the multi-stage time-optimal problem (docs/paper.md §2, eq. 11).

    Grid arrays have one row per grid point (K = Σ n_p + 1), midpoint arrays one row per
    interval (K − 1). Torques are RNEA(q, q̇, q̈) of the planner's model [N m].
    """

    speed_mps: float  # v_d, the constant tool speed of the speed-constrained stages (eq. 9)
    stage_dt_s: np.ndarray  # (N,) Δt_p [s]
    intervals_per_stage: np.ndarray  # (N,) n_p
    t_grid: np.ndarray  # (K,) [s]
    q_grid: np.ndarray  # (K, nq) [rad]
    qd_grid: np.ndarray  # (K, nq) [rad/s]
    qdd_grid: np.ndarray  # (K, nq) [rad/s^2]
    tau_grid: np.ndarray  # (K, nq) [N m]
    q_mid: np.ndarray  # (K-1, nq) [rad]
    qd_mid: np.ndarray  # (K-1, nq) [rad/s]
    qdd_mid: np.ndarray  # (K-1, nq) [rad/s^2]
    tau_mid: np.ndarray  # (K-1, nq) [N m]
    waypoint_index: np.ndarray  # (N+1,) grid index of each waypoint
    speed_constrained: np.ndarray  # (K,) bool: ‖J_v q̇‖ = v_d imposed at this grid point (eq. 5)
    tcp_speed_grid_mps: np.ndarray  # (K,) ‖J_v q̇‖ at the grid points [m/s]
    max_path_deviation_m: float  # max distance of dense TCP samples from the waypoint curve [m]
    stats: SolverStats
    max_path_curvature_per_m: float = float("nan")  # max TCP path curvature, dense samples [1/m]
    warm_start: SolverWarmStart | None = None  # of the last solve; None: not one solve's result

    @property
    def duration_s(self) -> float:
        """Total time T_f = Σ_p n_p Δt_p [s] (eq. 11)."""
        return float(self.t_grid[-1])

    @property
    def n_stages(self) -> int:
        return int(self.stage_dt_s.size)

    def sample(self, t: np.ndarray | float) -> TrajectorySample:
        """q, q̇, q̈ at times ``t`` [s] (clipped to [0, T_f]) by the interpolant of eq. 12."""
        return hermite_simpson_sample(
            self.t_grid, self.q_grid, self.qd_grid, self.qdd_grid, self.qd_mid, self.qdd_mid, t
        )

    def dense_times(self, samples_per_interval: int = 10) -> np.ndarray:
        """Times [s] that split every grid interval into ``samples_per_interval`` equal parts."""
        frac = np.arange(samples_per_interval) / samples_per_interval
        dt = np.diff(self.t_grid)
        inner = (self.t_grid[:-1, None] + dt[:, None] * frac[None, :]).ravel()
        return np.concatenate([inner, self.t_grid[-1:]])

    def cartesian_samples(
        self,
        robot: RobotModel,
        n_samples: int | None = None,
        min_spacing_m: float = 1e-7,
    ) -> tuple[np.ndarray, np.ndarray]:
        """TCP positions (M, 3) [m] and z axes (M, 3) in the world frame at ``n_samples``
        times equally spaced over [0, T_f] (default 20 per stage: 860 for 44 waypoints; the
        paper says 880) by FK of eq. 12. Samples closer than ``min_spacing_m`` [m] to the
        previous kept one (the slow rest ends) are dropped; the last sample is always kept."""
        n = 20 * self.n_stages if n_samples is None else int(n_samples)
        if n < 2:
            raise PlanningError(f"n_samples must be >= 2, got {n}")
        q = self.sample(np.linspace(0.0, self.duration_s, n)).q
        data = robot.new_data()
        poses = [robot.tcp_pose(qi, data) for qi in q]
        points = np.array([pose.translation for pose in poses])
        axes = np.array([pose.rotation[:, 2] for pose in poses])
        keep = _spaced_indices(points, min_spacing_m)
        return points[keep], axes[keep]

    def cartesian_path(
        self,
        robot: RobotModel,
        n_samples: int | None = None,
        n_segments: int | None = None,
        min_spacing_m: float = 1e-7,
    ) -> ArcLengthPath:
        """The Cartesian path of §3-4: ``cartesian_samples`` through Algorithm 1 at v_d
        (``ArcLengthPath.from_points``) with the TCP z axes as tool axes."""
        points, axes = self.cartesian_samples(robot, n_samples, min_spacing_m)
        return ArcLengthPath.from_points(points, self.speed_mps, n_segments, axes)


def hermite_simpson_sample(
    t_grid: np.ndarray,
    q_grid: np.ndarray,
    qd_grid: np.ndarray,
    qdd_grid: np.ndarray,
    qd_mid: np.ndarray,
    qdd_mid: np.ndarray,
    t: np.ndarray | float,
) -> TrajectorySample:
    """Eq. 12 on the grid ``t_grid`` (K,) with node values (K, n) and midpoint F (K-1, n)."""
    t = np.clip(np.atleast_1d(np.asarray(t, dtype=float)), t_grid[0], t_grid[-1])
    k = np.clip(np.searchsorted(t_grid, t, side="right") - 1, 0, t_grid.size - 2)
    h = (t_grid[k + 1] - t_grid[k])[:, None]
    tau = (t - t_grid[k])[:, None]

    q, _ = hermite_simpson_cubic(q_grid[k], qd_grid[k], qd_mid[k], qd_grid[k + 1], h, tau)
    qd, qdd = hermite_simpson_cubic(qd_grid[k], qdd_grid[k], qdd_mid[k], qdd_grid[k + 1], h, tau)
    return TrajectorySample(t, q, qd, qdd)


def hermite_simpson_cubic(x0, f0, fm, f1, h, tau):
    """Eq. 12 inside an interval of length ``h`` at ``tau`` ∈ [0, h]: X(τ) and Ẋ(τ) from X_k =
    ``x0`` and F_k, F_{k+½}, F_{k+1}. Arithmetic only: NumPy arrays or CasADi expressions."""
    c2 = 0.5 * (-3.0 * f0 + 4.0 * fm - f1) / h
    c3 = (2.0 * f0 - 4.0 * fm + 2.0 * f1) / (3.0 * h**2)
    return x0 + f0 * tau + c2 * tau**2 + c3 * tau**3, f0 + 2.0 * c2 * tau + 3.0 * c3 * tau**2


def waypoint_curve(points_world: np.ndarray) -> CubicSpline:
    """Cubic spline through the waypoints' TCP positions (M, 3) [m], parameter the cumulative
    chord length [m] (the same σ(φ) construction as ``ArcLengthPath.from_points``)."""
    points = np.asarray(points_world, dtype=float)
    chords = np.linalg.norm(np.diff(points, axis=0), axis=1)
    phi = np.concatenate([[0.0], np.cumsum(chords)])
    return CubicSpline(phi, points, bc_type="not-a-knot" if len(phi) > 3 else "natural")


def distance_to_curve(curve: CubicSpline, points_world: np.ndarray,
                      samples_per_piece: int = 64) -> np.ndarray:
    """Distance [m] of each point (P, 3) from the curve over its whole parameter range: nearest
    dense sample, then Newton steps on the foot-point condition (P − σ(φ))·σ'(φ) = 0."""
    points = np.atleast_2d(np.asarray(points_world, dtype=float))
    knots = curve.x
    pieces = zip(knots[:-1], knots[1:], strict=True)
    phi_dense = np.concatenate(
        [np.linspace(a, b, samples_per_piece, endpoint=False) for a, b in pieces] + [knots[-1:]])
    _, idx = cKDTree(curve(phi_dense)).query(points)
    phi = phi_dense[idx]
    d1, d2 = curve.derivative(1), curve.derivative(2)
    for _ in range(5):
        r = curve(phi) - points
        t = d1(phi)
        grad = np.sum(r * t, axis=1)
        hess = np.sum(t * t, axis=1) + np.sum(r * d2(phi), axis=1)
        step = np.where(hess > 0.0, grad / np.where(hess > 0.0, hess, 1.0), 0.0)
        phi = np.clip(phi - step, knots[0], knots[-1])
    return np.linalg.norm(curve(phi) - points, axis=1)


def _spaced_indices(points: np.ndarray, min_spacing_m: float) -> np.ndarray:
    """Indices of points kept so that consecutive kept points are ≥ ``min_spacing_m`` apart."""
    keep = [0]
    for i in range(1, len(points)):
        if np.linalg.norm(points[i] - points[keep[-1]]) >= min_spacing_m:
            keep.append(i)
    if keep[-1] != len(points) - 1:
        if len(keep) > 1:
            keep[-1] = len(points) - 1  # end exactly at the final point
        else:
            keep.append(len(points) - 1)
    return np.asarray(keep)
