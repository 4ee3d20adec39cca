"""Independent checks of a planned trajectory on dense samples of its continuous eq. 12
interpolant, with Pinocchio (``RobotModel`` methods, not the planner's CasADi functions)."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import pinocchio as pin

from planners.robot import RobotModel
from planners.trajectory import OptimalTrajectory, distance_to_curve, waypoint_curve
from planners.trajectory.collocation import DEFAULT_TORQUE_FRACTION

ACCELERATION_SLACK = 0.05  # dense |q̈| may exceed its bound by this share (between knots)
SPEED_SPREAD = 0.02  # (max − min) / v_d of the tool speed on the constant-speed stages
WAYPOINT_TOLERANCE_RAD = 1e-9
_MIN_CURVATURE_SPEED = 0.05  # curvature where the speed is at least this share of v_d


@dataclass(frozen=True)
class DenseChecks:
    """Dense-sample figures of one trajectory (world frame, SI units)."""

    samples: int
    acceleration_excess: float  # max_j,t |q̈_j| / q̈_max,j − 1
    velocity_excess: float  # max |q̇_j| / q̇_max,j − 1
    torque_ratio: float  # max |τ_j| / (torque_fraction effort_j)
    speed_spread: float  # (max − min) / v_d of ‖J_v q̇‖ on the constant-speed stages
    max_deviation_m: float  # TCP distance from the waypoint curve [m]
    waypoint_error_rad: float  # max |q(t_p) − q_d^p|
    max_curvature_per_m: float  # TCP path curvature where the speed ≥ 5 % of v_d [1/m]

    def failures(self, path_tolerance_m: float = 1e-3) -> list[str]:
        """The checks this trajectory fails (empty: all pass): q̈, speed spread, torque, tube,
        waypoints. ``velocity_excess`` is reported, not a pass/fail check (q̇ is bounded at
        knots and midpoints only, by both planners)."""
        out = []
        if self.acceleration_excess > ACCELERATION_SLACK:
            out.append(f"q̈ {self.acceleration_excess:+.2%} over its bound")
        if self.torque_ratio > 1.0:
            out.append(f"torque at {self.torque_ratio:.3f} of its bound")
        if not self.speed_spread <= SPEED_SPREAD:
            out.append(f"speed spread {self.speed_spread:.2%}")
        if self.max_deviation_m > path_tolerance_m:
            out.append(f"TCP {self.max_deviation_m * 1e3:.3f} mm from the waypoint curve")
        if self.waypoint_error_rad > WAYPOINT_TOLERANCE_RAD:
            out.append(f"waypoint error {self.waypoint_error_rad:.2e} rad")
        return out

    def as_dict(self) -> dict:
        return asdict(self)


def dense_checks(robot: RobotModel, trajectory: OptimalTrajectory, waypoints_q: np.ndarray,
                 torque_fraction: float = DEFAULT_TORQUE_FRACTION,
                 samples_per_interval: int = 10) -> DenseChecks:
    """The checks on ``samples_per_interval`` samples of every grid interval of
    ``trajectory.sample`` (eq. 12) against ``robot``'s limits and ``waypoints_q``."""
    t = trajectory.dense_times(samples_per_interval)
    s = trajectory.sample(t)
    model, data, frame = robot.model, robot.new_data(), robot.tcp_frame_id
    tau = np.empty_like(s.q)
    points, vel, acc = (np.empty((t.size, 3)) for _ in range(3))
    for i, (q, qd, qdd) in enumerate(zip(s.q, s.qd, s.qdd, strict=True)):
        tau[i] = pin.rnea(model, data, q, qd, qdd)
        pin.forwardKinematics(model, data, q, qd, qdd)
        pin.updateFramePlacements(model, data)
        points[i] = data.oMf[frame].translation
        vel[i] = pin.getFrameVelocity(model, data, frame, pin.LOCAL_WORLD_ALIGNED).linear
        acc[i] = pin.getFrameClassicalAcceleration(model, data, frame,
                                                   pin.LOCAL_WORLD_ALIGNED).linear
    speed = np.linalg.norm(vel, axis=1)
    grid, mask = trajectory.t_grid, trajectory.speed_constrained
    inside = (t >= grid[mask][0]) & (t <= grid[mask][-1]) if mask.any() else np.zeros_like(t,
                                                                                          bool)
    spread = float(np.ptp(speed[inside]) / trajectory.speed_mps) if inside.any() else np.nan
    fast = speed >= _MIN_CURVATURE_SPEED * trajectory.speed_mps
    kappa = np.linalg.norm(np.cross(vel[fast], acc[fast]), axis=1) / speed[fast] ** 3
    tcp_wp = np.array([robot.tcp_pose(q, data).translation for q in waypoints_q])
    q_wp = trajectory.sample(grid[trajectory.waypoint_index]).q
    return DenseChecks(
        samples=int(t.size),
        acceleration_excess=float(np.max(np.abs(s.qdd) / robot.acceleration_limits) - 1.0),
        velocity_excess=float(np.max(np.abs(s.qd) / robot.velocity_limits) - 1.0),
        torque_ratio=float(np.max(np.abs(tau) / (torque_fraction * robot.effort_limits))),
        speed_spread=spread,
        max_deviation_m=float(np.max(distance_to_curve(waypoint_curve(tcp_wp), points))),
        waypoint_error_rad=float(np.max(np.abs(q_wp - np.asarray(waypoints_q)))),
        max_curvature_per_m=float(kappa.max()) if kappa.size else 0.0)
