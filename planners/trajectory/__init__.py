"""The trajectory stage: joint waypoints → the time-optimal constant-speed trajectory.

- ``result``: what every planner returns (``OptimalTrajectory``, its eq. 12 interpolant) and
  the waypoint curve the tool path is held to;
- ``collocation``: the paper's multi-stage Hermite–Simpson problem (``plan_time_optimal``),
  the reference every other method is checked against;
- ``path_parameter``: the same problem with the constant-speed stages in the tool's arc
  length (``plan_path_parameter``), and ``dense_checks`` for either planner's result;
- ``pieces``: a program planned in pieces split at its turns (``plan_program_in_pieces``),
  locally or on any executor (Ray tasks); ``moved_start``: one piece's solution moved onto
  another's waypoints, its start;
- ``dynamics`` and ``nlp_blocks``: the CasADi model of the arm and the constraint blocks with
  their exact, compiled derivatives, shared by both methods.

The package exports ``result``'s names; the planners are imported from their modules (CasADi
is loaded only by those).
"""

from planners.trajectory.result import (
    OptimalTrajectory,
    SolverStats,
    SolverWarmStart,
    TrajectorySample,
    distance_to_curve,
    hermite_simpson_cubic,
    hermite_simpson_sample,
    waypoint_curve,
)

__all__ = ["OptimalTrajectory", "SolverStats", "SolverWarmStart", "TrajectorySample",
           "distance_to_curve", "hermite_simpson_cubic", "hermite_simpson_sample",
           "waypoint_curve"]
