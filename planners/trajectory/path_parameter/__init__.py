"""Time-optimal constant-speed planning with the interior in the path parameter
(docs/path_parameter.md): ``plan_path_parameter`` solves ``plan_time_optimal``'s problem with
the constant-speed stages as a joint path q(s) in the tool's arc length."""

from planners.trajectory.path_parameter.checks import DenseChecks, dense_checks
from planners.trajectory.path_parameter.options import PathParameterOptions
from planners.trajectory.path_parameter.planner import plan_path_parameter

__all__ = ["DenseChecks", "PathParameterOptions", "dense_checks", "plan_path_parameter"]
