"""Finishing programs: patterns over a part's surface -> tool poses -> joint waypoints."""

from planners.programs.joint_waypoints import (
    DEFAULT_SEED_Q,
    FinishingPath,
    JointWaypoints,
    UnreachableWaypointError,
    joint_waypoints,
)
from planners.programs.raster import (
    DEFAULT_CONTACT_SPOT_RADIUS_M,
    DEFAULT_OVERLAP,
    TURN_SHAPES,
    EmptyRegionError,
    RasterError,
    RasterGeometryError,
    RasterPath,
    RasterPattern,
    RasterWaypoints,
    StepOverError,
    UnreachablePassError,
    raster_path,
    raster_waypoints,
)
from planners.programs.raster_regions import RasterGap
from planners.programs.weave import (
    DEFAULT_WAYPOINT_COUNT,
    WeavePattern,
    weave_path,
    weave_waypoints,
)

__all__ = [
    "DEFAULT_CONTACT_SPOT_RADIUS_M",
    "DEFAULT_OVERLAP",
    "DEFAULT_SEED_Q",
    "DEFAULT_WAYPOINT_COUNT",
    "TURN_SHAPES",
    "EmptyRegionError",
    "FinishingPath",
    "JointWaypoints",
    "RasterError",
    "RasterGap",
    "RasterGeometryError",
    "RasterPath",
    "RasterPattern",
    "RasterWaypoints",
    "StepOverError",
    "UnreachablePassError",
    "UnreachableWaypointError",
    "WeavePattern",
    "joint_waypoints",
    "raster_path",
    "raster_waypoints",
    "weave_path",
    "weave_waypoints",
]
