"""Finishing programs: patterns over a part's surface -> tool poses -> joint waypoints."""

from planners.programs.joint_waypoints import (
    DEFAULT_SEED_Q,
    FinishingPath,
    JointWaypoints,
    UnreachableWaypointError,
    joint_waypoints,
)
from planners.programs.weave import (
    DEFAULT_WAYPOINT_COUNT,
    WeavePattern,
    weave_path,
    weave_waypoints,
)

__all__ = [
    "DEFAULT_SEED_Q",
    "DEFAULT_WAYPOINT_COUNT",
    "FinishingPath",
    "JointWaypoints",
    "UnreachableWaypointError",
    "WeavePattern",
    "joint_waypoints",
    "weave_path",
    "weave_waypoints",
]
