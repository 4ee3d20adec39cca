"""The raster: a boustrophedon (snake) of parallel passes over a part's finishing region.

Geometry, all in the part's surface frame (x, y in the approach plane, z = h(x, y)):

- **Region**: the footprint points at least ``margin_m`` from its edge
  (``HeightSurface.inside(x, y, margin_m)``).
- **Passes** run along the plan direction d = (cos θ, sin θ) (θ = ``direction_rad``; default:
  the footprint's long axis). With u the plan coordinate along d and c across it, pass k is a
  curve c_k(u): neighbouring passes are ``step_over_m`` apart *measured on the surface,
  perpendicular to the pass* (the cross-section arc ∫ √(1 + (∂h/∂c)²) dc at u = const, divided by
  the factor that takes it perpendicular to a pass that is not straight along u), so a sloped part
  gets the same step-over as a flat one. The passes are centred on the region (the leftover width is
  split between both sides at the region's middle u) and each runs over the u-interval where it is
  inside the region, so every pass point is ≥ ``margin_m`` from the footprint's edge.
- **Snake order**: pass k+1 runs opposite to pass k; a **turn** joins the end of one to the
  start of the next beyond the pass ends (in the margin band): ``"semicircle"`` (a half circle
  on the segment between the two pass ends, in the plan) or ``"u"`` (straight legs of half the
  ends' distance along the travel, then the half circle). Turn points must lie on the part.
- **Waypoints**: equal arc length on each pass (at most ``waypoint_spacing_m`` apart, on the
  surface), plus graded ones near each pass end (3, 9, 27, ... times the turn's point spacing
  from the end, below half the pass spacing), ``turn_waypoints`` interior points on each turn.
  Without the graded ones the cubic spline of the waypoint curve rings where the dense turn
  meets the sparse pass and takes the pass off its line (2.4 mm on the saddle at 0.1 m spacing:
  the removal map's CoV 0.22 against 0.06 with them).
- **Tool frames**: z into the surface (−normal); with ``hold_roll`` (default) the tool y axis
  is the pass direction d projected onto the tangent plane everywhere, passes back and turns
  included: the pad is axisymmetric, so the wrist does not turn over at each turn. Without it
  y follows the travel (flipped on every other pass, like ``FinishingPath.along``).
- **Wrist**: the reference controller turns the tool's y onto the direction of travel all the
  same (eq. 32), up to half a turn of the last joint at each turn, so the last joint is moved
  by whole turns (the same poses) to centre the run's angles in its limits
  (``run_wrist_angles``).

Errors, all before any solve: ``StepOverError`` (step-over above the pad's contact diameter),
``EmptyRegionError`` (the margin leaves no region, or no pass fits), ``RasterGeometryError``
(a pass crosses a gap of the region, a turn leaves the part), ``UnreachablePassError`` (IK,
naming the pass, or a last joint without room for the run's turns).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from planners.parts.workpiece import Workpiece
from planners.programs.joint_waypoints import (
    FinishingPath,
    JointWaypoints,
    UnreachableWaypointError,
    joint_waypoints,
)
from planners.robot import DEFAULT_CONTACT_SPOT_RADIUS_M, RobotModel
from planners.trajectory import waypoint_curve

DEFAULT_OVERLAP = 0.7
"""Share of the contact diameter two neighbouring passes overlap: step-over = (1 − 0.7)·2a =
0.6 a. The cross-pass CoV of a Hertzian spot (``surface_finish_env.removal.cross_pass_cov``) is
0.017 there, 0.036 at 0.8 a and 0.21 at a, without feed; with the feed (v/(ωa) = 0.13 on the blade,
the snake's passes alternating direction shift the removal to alternate sides) 0.06 at 0.6 a
against 0.13 at 0.8 a."""

TURN_SHAPES = ("semicircle", "u")

_COAXIAL = 0.999  # |last joint axis · tool z| above which the last joint rolls the tool
_WRIST_MARGIN_RAD = 0.1  # kept from the last joint's limits by the run's wrist angles
_DENSE_STEP_M = 5e-4  # plan sampling of the pass curves and the cross-section arc
_GRADING = 3.0  # ratio of successive waypoint distances from a pass end


class RasterError(ValueError):
    """A raster program that cannot be made (base of the named errors below)."""


class StepOverError(RasterError):
    """The step-over exceeds the pad's contact diameter: stripes between passes stay
    unfinished."""


class EmptyRegionError(RasterError):
    """The margin leaves no region of the part (or no pass fits in it)."""


class RasterGeometryError(RasterError):
    """A pass crosses a gap of the region, or a turn leaves the part."""


class UnreachablePassError(UnreachableWaypointError):
    """A waypoint of a pass or turn has no IK solution on the program's branch, or one
    outside the joint limits."""


@dataclass(frozen=True)
class RasterPattern:
    """A snake raster over the region (module docstring). Lengths [m], angles [rad]."""

    step_over_m: float | None = None  # on the surface; None: (1 − overlap) · 2 · spot radius
    overlap: float = DEFAULT_OVERLAP
    contact_spot_radius_m: float = DEFAULT_CONTACT_SPOT_RADIUS_M
    margin_m: float = 0.02  # pass points at least this far from the footprint's edge
    direction_rad: float | None = None  # pass direction from surface-frame x; None: long axis
    reverse: bool = False  # start from the last pass (the other side of the region)
    turn: str = "semicircle"  # TURN_SHAPES
    waypoint_spacing_m: float = 0.05  # max surface distance between pass waypoints
    turn_waypoints: int = 5  # interior waypoints on each turn
    hold_roll: bool = True  # tool y along the pass direction everywhere (no wrist turn-over)

    def __post_init__(self) -> None:
        for name in ("contact_spot_radius_m", "waypoint_spacing_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"RasterPattern.{name} must be > 0, got {value}")
        if not (math.isfinite(self.overlap) and 0.0 <= self.overlap < 1.0):
            raise ValueError(f"RasterPattern.overlap must lie in [0, 1), got {self.overlap}")
        if not (math.isfinite(self.margin_m) and self.margin_m >= 0.0):
            raise ValueError(f"RasterPattern.margin_m must be >= 0, got {self.margin_m}")
        if self.step_over_m is not None:
            if not (math.isfinite(self.step_over_m) and self.step_over_m > 0.0):
                raise ValueError(f"RasterPattern.step_over_m must be > 0, got {self.step_over_m}")
            diameter = 2.0 * self.contact_spot_radius_m
            if self.step_over_m > diameter:
                raise StepOverError(
                    f"step-over {self.step_over_m * 1e3:.2f} mm exceeds the pad's contact "
                    f"diameter {diameter * 1e3:.2f} mm: stripes between passes stay unfinished")
        if self.direction_rad is not None and not math.isfinite(self.direction_rad):
            raise ValueError(f"RasterPattern.direction_rad must be finite, got "
                             f"{self.direction_rad}")
        if self.turn not in TURN_SHAPES:
            raise ValueError(f"RasterPattern.turn must be one of {TURN_SHAPES}, got {self.turn!r}")
        if not (isinstance(self.turn_waypoints, int) and self.turn_waypoints >= 1):
            raise ValueError(f"RasterPattern.turn_waypoints must be an int >= 1, got "
                             f"{self.turn_waypoints!r}")

    @property
    def step_over(self) -> float:
        """The step-over on the surface [m] (the given one, or the overlap's)."""
        if self.step_over_m is not None:
            return self.step_over_m
        return (1.0 - self.overlap) * 2.0 * self.contact_spot_radius_m


@dataclass(frozen=True)
class RasterPath:
    """A raster program on a part: the ``FinishingPath`` and what each point is (world frame)."""

    path: FinishingPath
    on_pass: np.ndarray  # (N,) bool: the point lies on a pass (False: inside a turn)
    pass_index: np.ndarray  # (N,) int: the pass of the point, −1 inside a turn
    points_part: np.ndarray  # (N, 3) the same points in the part's surface frame [m]
    step_over_m: float  # on the surface [m]
    direction_part: np.ndarray  # (2,) unit pass direction d in the surface frame's x-y plane
    pattern: RasterPattern

    @property
    def n_passes(self) -> int:
        return int(self.pass_index.max()) + 1

    def stage_on_pass(self) -> np.ndarray:
        """(N−1,) bool: stage i (waypoint i → i+1) joins two points of one pass."""
        same = self.pass_index[1:] == self.pass_index[:-1]
        return same & self.on_pass[1:] & self.on_pass[:-1]


@dataclass(frozen=True)
class RasterWaypoints:
    """Joint waypoints of a raster program and the program itself."""

    joints: JointWaypoints
    raster: RasterPath

    @property
    def q(self) -> np.ndarray:
        return self.joints.q


def raster_path(workpiece: Workpiece, pattern: RasterPattern = RasterPattern()  # noqa: B008
                ) -> RasterPath:
    """The raster ``pattern`` over ``workpiece``'s region (module docstring); named errors
    (``RasterError``) for a pattern that does not fit the part."""
    surface = workpiece.surface
    step = pattern.step_over
    x0, x1, y0, y1 = surface.bounds_m
    theta = pattern.direction_rad
    if theta is None:
        theta = 0.0 if (x1 - x0) >= (y1 - y0) else 0.5 * math.pi
    d = np.array([math.cos(theta), math.sin(theta)])
    n = np.array([-d[1], d[0]])
    corners = np.array([[x0, y0], [x0, y1], [x1, y0], [x1, y1]])
    u_lo, u_hi = (corners @ d).min(), (corners @ d).max()
    c_lo, c_hi = (corners @ n).min(), (corners @ n).max()
    u = np.linspace(u_lo, u_hi, max(3, int(math.ceil((u_hi - u_lo) / _DENSE_STEP_M)) + 1))
    c = np.linspace(c_lo, c_hi, max(3, int(math.ceil((c_hi - c_lo) / _DENSE_STEP_M)) + 1))

    def plan(uu: np.ndarray, cc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return uu * d[0] + cc * n[0], uu * d[1] + cc * n[1]

    U, C = np.meshgrid(u, c, indexing="ij")  # (nu, nc)
    inside = surface.inside(*plan(U, C), pattern.margin_m)
    if not inside.any():
        raise EmptyRegionError(
            f"a margin of {pattern.margin_m * 1e3:.1f} mm leaves no region of {workpiece.name}")
    # cumulative cross-section arc A(u, c) on the surface, from c_lo
    h = surface.height(*plan(U, C))
    seg = np.sqrt(np.diff(C, axis=1) ** 2 + np.diff(h, axis=1) ** 2)
    arc = np.concatenate([np.zeros((u.size, 1)), np.cumsum(seg, axis=1)], axis=1)
    rows = np.flatnonzero(inside.any(axis=1))
    mid = rows[np.argmin(np.abs(u[rows] - 0.5 * (u[rows[0]] + u[rows[-1]])))]
    cols = np.flatnonzero(inside[mid])
    width = arc[mid, cols[-1]] - arc[mid, cols[0]]
    n_passes = int(math.floor(width / step + 1e-9)) + 1
    start = arc[mid, cols[0]] + 0.5 * (width - (n_passes - 1) * step)
    # pass k at arc position start_k(u) = A(u, c_0(u)) + k s, c_0 the first pass's plan offset
    c_first = float(np.interp(start, arc[mid], c))
    a_first = np.array([np.interp(c_first, c, arc[i]) for i in range(u.size)])

    passes = []
    target, ck = a_first.copy(), np.full(u.size, np.nan)
    for k in range(n_passes):
        if k > 0:  # the step along u = const that is ``step`` perpendicular to pass k-1
            target = target + step / _perpendicular_factor(surface, plan, d, n, u, ck)
        ck = np.array([np.interp(target[i], arc[i], c, right=np.nan) for i in range(u.size)])
        dist = surface.edge_distance_m(*plan(u, np.nan_to_num(ck, nan=c_hi))) - pattern.margin_m
        dist = np.where(np.isfinite(ck), dist, -1.0)
        good = np.flatnonzero(dist >= 0.0)
        if good.size < 2:
            continue
        if good[-1] - good[0] + 1 != good.size:
            raise RasterGeometryError(
                f"pass {len(passes)} of the raster on {workpiece.name} crosses a gap of the "
                f"region (holes or a non-convex footprint: split the region)")
        i0, i1 = good[0], good[-1]
        ua = u[i0] if i0 == 0 else _root(u[i0 - 1], u[i0], dist[i0 - 1], dist[i0])
        ub = u[i1] if i1 == u.size - 1 else _root(u[i1], u[i1 + 1], dist[i1], dist[i1 + 1])
        passes.append(_pass_points(workpiece, plan, u, ck, ua, ub, pattern.waypoint_spacing_m,
                                   _turn_point_spacing(step, pattern)))
    if not passes:
        raise EmptyRegionError(f"no pass fits in the region of {workpiece.name} left by a margin "
                               f"of {pattern.margin_m * 1e3:.1f} mm")
    if pattern.reverse:
        passes = passes[::-1]

    pieces, on_pass, index = [], [], []
    for k, (uu, cc) in enumerate(passes):
        if k % 2 == 1:
            uu, cc = uu[::-1], cc[::-1]
        if k > 0:
            tu, tc = _turn(pieces[-1][0], pieces[-1][1], uu[0], cc[0], pattern)
            bad = ~surface.inside(*plan(tu, tc), 0.0)
            if bad.any():
                raise RasterGeometryError(
                    f"the turn between passes {k - 1} and {k} leaves {workpiece.name} (margin "
                    f"{pattern.margin_m * 1e3:.1f} mm is too narrow for it)")
            pieces.append((tu, tc))
            on_pass.append(np.zeros(tu.size, bool))
            index.append(np.full(tu.size, -1))
        pieces.append((uu, cc))
        on_pass.append(np.ones(uu.size, bool))
        index.append(np.full(uu.size, k))
    uu = np.concatenate([p[0] for p in pieces])
    cc = np.concatenate([p[1] for p in pieces])
    x, y = plan(uu, cc)
    points, normals = workpiece.surface_point(x, y)
    d_world = workpiece.R_world_workpiece @ np.array([d[0], d[1], 0.0])
    if pattern.hold_roll:
        travel = np.broadcast_to(d_world, points.shape)
    else:
        travel = np.gradient(points, axis=0)
    local = np.stack([x, y, surface.height(x, y)], axis=1)
    return RasterPath(FinishingPath.along(points, normals, travel), np.concatenate(on_pass),
                      np.concatenate(index), local, step, d, pattern)


def raster_waypoints(robot: RobotModel, workpiece: Workpiece,
                     pattern: RasterPattern = RasterPattern(),  # noqa: B008
                     q_seed: np.ndarray | None = None) -> RasterWaypoints:
    """IK of the raster's tool poses on one branch (``joint_waypoints``, continuation over the
    whole program), every waypoint inside the joint limits; ``UnreachablePassError`` naming
    the pass (or turn) of the first waypoint that fails."""
    raster = raster_path(workpiece, pattern)
    try:
        joints = joint_waypoints(robot, raster.path, q_seed)
    except UnreachableWaypointError as exc:
        raise UnreachablePassError(f"{_where(raster, exc)}: {exc}") from exc
    joints = replace(joints, q=_room_for_the_heading(robot, raster, joints.q))
    outside = (joints.q < robot.position_lower) | (joints.q > robot.position_upper)
    if outside.any():
        i, j = np.argwhere(outside)[0]
        raise UnreachablePassError(
            f"{_where_index(raster, int(i))}: waypoint {i} needs joint {j} at "
            f"{joints.q[i, j]:.4f} rad, outside its limits")
    return RasterWaypoints(joints, raster)


def run_wrist_angles(robot: RobotModel, raster: RasterPath, q: np.ndarray) -> np.ndarray | None:
    """The last joint's angle [rad] at each waypoint (N,) when the tool's y axis is turned
    from the program's frame onto the direction of travel about the tool axis, as the
    reference controller turns it (docs/paper.md §5: the commanded velocity is along tool y,
    eq. 32): with the roll held, half a turn at each turn of the snake, one way and back.
    ``None`` where the last joint does not turn the tool about its axis (a tool off the
    flange axis)."""
    data = robot.new_data()
    tool_z = raster.path.R_world_tool[:, :, 2]
    tool_y = raster.path.R_world_tool[:, :, 1]
    axis = np.array([robot.tcp_jacobian_world(qi, data)[3:, -1] for qi in q])  # last joint
    along = np.sum(axis * tool_z, axis=1)
    if np.min(np.abs(along)) < _COAXIAL:
        return None
    curve = waypoint_curve(raster.path.points_world)  # the TCP's: IK put it on every point
    travel = curve(curve.x, 1)  # the tangent of the waypoint curve the controller follows
    travel -= np.sum(travel * tool_z, axis=1, keepdims=True) * tool_z
    heading = np.arctan2(np.sum(np.cross(tool_y, travel) * tool_z, axis=1),
                         np.sum(tool_y * travel, axis=1))  # tool y → travel, about tool z
    return q[:, -1] + np.sign(along) * np.unwrap(heading)


def _room_for_the_heading(robot: RobotModel, raster: RasterPath, q: np.ndarray) -> np.ndarray:
    """``q`` with the last joint moved by whole turns (the same tool poses) so that the wrist
    angles of the run (``run_wrist_angles``, and the program's own) are centred in its
    limits; ``UnreachablePassError`` if they do not fit. Continuation IK from the seed can
    start the wrist near a limit, and the first half turn then runs into it (the whole dome
    at the default margin: wrist 3 from −3.69 rad toward its −2π limit)."""
    run = run_wrist_angles(robot, raster, q)
    if run is None:
        return q
    low, high = min(run.min(), q[:, -1].min()), max(run.max(), q[:, -1].max())
    lower, upper = robot.position_lower[-1], robot.position_upper[-1]
    turns = round((0.5 * (lower + upper) - 0.5 * (low + high)) / (2.0 * math.pi))
    shift = 2.0 * math.pi * turns
    if low + shift < lower + _WRIST_MARGIN_RAD or high + shift > upper - _WRIST_MARGIN_RAD:
        raise UnreachablePassError(
            f"the run turns the tool about its axis with the direction of travel: the last "
            f"joint needs {high - low:.3f} rad ({low + shift:.3f} to {high + shift:.3f} rad), "
            f"more than its limits [{lower:.3f}, {upper:.3f}] rad leave")
    out = q.copy()
    out[:, -1] += shift
    return out


def _where(raster: RasterPath, exc: UnreachableWaypointError) -> str:
    words = str(exc).split()
    index = int(words[1]) if len(words) > 1 and words[0] == "waypoint" and words[1].isdigit() \
        else -1
    return _where_index(raster, index) if index >= 0 else "raster"


def _where_index(raster: RasterPath, i: int) -> str:
    k = int(raster.pass_index[i])
    if k >= 0:
        return f"pass {k} of {raster.n_passes}"
    later = raster.pass_index[i:]
    return f"the turn before pass {int(later[later >= 0][0])}"


def _perpendicular_factor(surface, plan, d: np.ndarray, n: np.ndarray, u: np.ndarray,
                          ck: np.ndarray) -> np.ndarray:
    """sin of the angle between a pass's surface tangent t and the cross-section tangent b at
    each u: a step of arc δ along u = const is δ·sin(t, b) perpendicular to the pass (first
    order). In (u, c, z): t = (1, c', h_u + c' h_c), b = (0, 1, h_c). 1 where c is undefined."""
    finite = np.isfinite(ck)
    out = np.ones(u.size)
    if finite.sum() < 3:
        return out
    uu, cc = u[finite], ck[finite]
    _, h_x, h_y = surface.derivatives(*plan(uu, cc))[:3]
    h_u = h_x * d[0] + h_y * d[1]
    h_c = h_x * n[0] + h_y * n[1]
    slope = np.gradient(cc, uu)
    t = np.stack([np.ones_like(uu), slope, h_u + slope * h_c], axis=1)
    b = np.stack([np.zeros_like(uu), np.ones_like(uu), h_c], axis=1)
    sin = np.linalg.norm(np.cross(t, b), axis=1) / (np.linalg.norm(t, axis=1)
                                                      * np.linalg.norm(b, axis=1))
    out[finite] = sin
    return out


def _root(ua: float, ub: float, fa: float, fb: float) -> float:
    """Zero of the linear interpolant between (ua, fa < 0 ≤ fb) or (fa ≥ 0 > fb)."""
    return float(ua + (ub - ua) * fa / (fa - fb)) if fa != fb else float(ua)


def _pass_points(workpiece: Workpiece, plan, u: np.ndarray, ck: np.ndarray, ua: float,
                 ub: float, spacing_m: float,
                 end_spacing_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Plan coordinates (u, c) of the waypoints of one pass, from ua to ub: equal arc length
    at most ``spacing_m`` apart, and graded toward both ends from ``end_spacing_m`` [m]."""
    finite = np.isfinite(ck)
    dense_u = np.linspace(ua, ub, max(3, int(math.ceil((ub - ua) / _DENSE_STEP_M)) + 1))
    dense_c = np.interp(dense_u, u[finite], ck[finite])
    p, _ = workpiece.surface_point(*plan(dense_u, dense_c))
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
    count = max(2, int(math.ceil(s[-1] / spacing_m - 1e-9)) + 1)
    arc = np.linspace(0.0, s[-1], count)
    # graded ends: 3, 9, 27, ... x the turn's point spacing from each end while below half the
    # pass spacing, so the waypoint curve's cubic spline does not ring where the dense turn
    # meets the sparse pass (without: a pass 1 mm off its line at 50 mm spacing, 2.4 mm at 100 mm,
    # on the saddle; with: 0.25 mm at 100 mm)
    ends = end_spacing_m * _GRADING ** np.arange(1, 32)
    ends = ends[ends < 0.5 * s[-1] / (count - 1)]
    arc = np.unique(np.concatenate([arc, ends, s[-1] - ends]))
    uu = np.interp(arc, s, dense_u)
    return uu, np.interp(uu, u[finite], ck[finite])


def _turn_point_spacing(step_m: float, pattern: RasterPattern) -> float:
    """Arc length between the points of a turn joining passes ``step_m`` apart [m]."""
    half_circle = 0.5 * math.pi * step_m
    total = half_circle if pattern.turn == "semicircle" else half_circle + step_m
    return total / (pattern.turn_waypoints + 1)


def _turn(u_end: np.ndarray, c_end: np.ndarray, u_next: float, c_next: float,
          pattern: RasterPattern) -> tuple[np.ndarray, np.ndarray]:
    """Interior plan points of the turn from the last point of (u_end, c_end) to
    (u_next, c_next), beyond the pass end (in the direction of the finished pass's travel)."""
    a = np.array([u_end[-1], c_end[-1]])
    b = np.array([u_next, c_next])
    travel = a - np.array([u_end[-2], c_end[-2]])
    chord = b - a
    diameter = float(np.linalg.norm(chord))
    e_chord = chord / diameter
    out = np.array([-e_chord[1], e_chord[0]])
    if out @ travel < 0.0:
        out = -out
    m = pattern.turn_waypoints
    if pattern.turn == "semicircle":
        phi = np.pi * np.arange(1, m + 1) / (m + 1)
        centre = 0.5 * (a + b)
        pts = centre - 0.5 * diameter * np.cos(phi)[:, None] * e_chord \
            + 0.5 * diameter * np.sin(phi)[:, None] * out
    else:  # "u": legs of half the chord along the travel, then the half circle
        leg = 0.5 * diameter
        # arc-length parameter over leg + half circle + leg, m interior points equally spaced
        total = 2.0 * leg + 0.5 * np.pi * diameter
        s = total * np.arange(1, m + 1) / (m + 1)
        pts = np.empty((m, 2))
        for i, si in enumerate(s):
            if si <= leg:
                pts[i] = a + si * out
            elif si >= total - leg:
                pts[i] = b + (total - si) * out
            else:
                phi = (si - leg) / (0.5 * diameter)
                pts[i] = (0.5 * (a + b) + leg * out - 0.5 * diameter * np.cos(phi) * e_chord
                          + 0.5 * diameter * np.sin(phi) * out)
    return pts[:, 0], pts[:, 1]
