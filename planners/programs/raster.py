"""The raster: a boustrophedon (snake) of parallel passes over a part's finishing region.

Geometry, all in the part's surface frame (x, y in the approach plane, z = h(x, y)):

- **Region**: the footprint points at least ``margin_m`` from its edge, holes included
  (``HeightSurface.edge_distance_m``); a scan's gaps wider than ``gap_size_m`` (default: the
  contact diameter 2a) are holes too unless ``fill_gaps``, the smaller ones are finished over
  and listed (``RasterPath.gaps``; ``raster_regions``).
- **Passes** run along the plan direction d = (cos θ, sin θ) (θ = ``direction_rad``; default:
  the footprint's long axis). With u the plan coordinate along d and c across it, pass k is a
  curve c_k(u): neighbouring passes are ``step_over_m`` apart *measured on the surface,
  perpendicular to the pass* (the cross-section arc ∫ √(1 + (∂h/∂c)²) dc at u = const, divided by
  the factor that takes it perpendicular to a pass that is not straight along u), so a sloped part
  gets the same step-over as a flat one. The passes are centred on the region (the leftover width is
  split between both sides at the region's middle u) and each runs over the u-intervals where it
  is inside the region (one pass per interval: a line split by a hole or a bay of the outline
  gives several), so every pass point is ≥ ``margin_m`` from the footprint's edge (up to a dip
  to half of it, shorter than the spot radius, at a ragged sampled edge:
  ``raster_regions.pass_pieces``).
- **Cells and snake order**: the passes form boustrophedon cells (consecutive lines whose
  pieces continue one another one to one, ``raster_regions.cells``); in a cell pass j+1 runs
  opposite to pass j and a **turn** joins the end of one to the start of the next beyond the
  pass ends (in the margin band): ``"semicircle"`` (a half circle on the segment between the
  two pass ends, in the plan) or ``"u"`` (straight legs of half the ends' distance along the
  travel, then the half circle). A turn stays on the part and ``hole_clearance`` off its
  holes (the pad's radius plus ``tracking_allowance_m``, at most the margin; joins too, and
  a pass's dip below the margin); where the turn on the ends' chord does not (or the ends lie
  more than a step-over apart along the passes), the turn is made at the farther end (the
  nearer pass continued along its line), else at the nearer end, else both ends move inward
  by ½, 1, 2, ... step-overs (``RasterPath.end_trims_m``); where nothing fits, the cell is
  split there.
- **Joins**: the cells run in turn (the nearest next, greedy), each joined to the next by a
  move in contact along the part (``raster_regions.join_path``: straight where it keeps the
  margin from the edge, else around the holes on a grid of the region), its points flagged
  ``in_join`` and off the passes (``stage_on_pass`` is False there). Where the greedy order
  winds the heading of travel (``path_heading``) more than ``_WINDING_BUDGET_RAD``, the cells'
  order and the corner each is entered at (its first or last pass, either end) are chosen
  instead so that it winds least (``_unwound``): the last joint follows that heading.
- **Waypoints**: equal arc length on each pass (at most ``waypoint_spacing_m`` apart, on the
  surface), plus graded ones near each pass end (3, 9, 27, ... times the turn's point spacing
  from the end, below half the pass spacing), ``turn_waypoints`` interior points on each turn.
  Without the graded ones the cubic spline of the waypoint curve rings where the dense turn
  meets the sparse pass and takes the pass off its line, which shows in the removal map's
  uniformity (measured: docs/finishing.md, "What made these figures").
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
(only where two cells cannot be joined on the part at all), ``UnreachablePassError`` (IK,
naming the pass, turn or join, or a last joint without room for the run's turns). What the
raster does with holes, gaps and margins: docs/regions.md.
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
from planners.programs.raster_regions import (
    RasterGap,
    cells,
    join_path,
    pass_pieces,
    region_edge,
)
from planners.robot import DEFAULT_CONTACT_SPOT_RADIUS_M, RobotModel, ToolSpec
from planners.trajectory import waypoint_curve

DEFAULT_OVERLAP = 0.7
"""Share of the contact diameter two neighbouring passes overlap: step-over = (1 − 0.7)·2a =
0.6 a. The cross-pass CoV of a Hertzian spot (``surface_finish_env.removal.cross_pass_cov``) is
lowest there once the feed is counted (v/(ωa) on the blade: the snake's passes alternating
direction shift the removal to alternate sides), while 0.8 a is best without feed; the table
is in docs/finishing.md, "The step-over"."""

TURN_SHAPES = ("semicircle", "u")

TRACKING_ALLOWANCE_M = 1e-3
"""Room [m] the program leaves around a hole beyond the pad's radius, for the tool's path
tolerance: the planners hold the TCP within ``path_tolerance_m`` (1 mm) of the waypoint curve
(``plan_time_optimal``, ``PathParameterOptions``), and the controller tracks the plan with an
error of its own, so a turn placed at the pad's radius exactly lets the pad over the hole's
edge. The planner's tolerance is the bound the project sets on the tool's distance from the
program; ``tests/test_raster_regions.py`` checks that the two stay equal."""

_COAXIAL = 0.999  # |last joint axis · tool z| above which the last joint rolls the tool
_WRIST_MARGIN_RAD = 0.1  # kept from the last joint's limits by the run's wrist angles
# the winding (span of ``path_heading``) of a program of several snakes that a last joint of
# ±2π (the UR's) takes at any phase of its wrist, less the arm's own wrist motion over a part
_WINDING_BUDGET_RAD = 2.0 * math.pi - 2.0 * _WRIST_MARGIN_RAD - 0.5
_DENSE_STEP_M = 5e-4  # plan sampling of the pass curves and the cross-section arc
_GRADING = 3.0  # ratio of successive waypoint distances from a pass end
_SLOPE_WINDOW_M = 5e-3  # half width of the window a line's plan slope is taken over
_CHECK_POINTS = 48  # interior points a turn is checked at against the region's edge
_PASS, _TURN, _JOIN = 0, 1, 2  # what a program point is


class RasterError(ValueError):
    """A raster program that cannot be made (base of the named errors below)."""


class StepOverError(RasterError):
    """The step-over exceeds the pad's contact diameter: stripes between passes stay
    unfinished."""


class EmptyRegionError(RasterError):
    """The margin leaves no region of the part (or no pass fits in it)."""


class RasterGeometryError(RasterError):
    """Two cells of the region cannot be joined by a move on the part."""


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
    gap_size_m: float | None = None  # scan gaps up to this wide are finished over; None: 2 a
    fill_gaps: bool = False  # finish over every gap of a scan (none is a hole)
    pad_radius_m: float = ToolSpec().pad_radius_m  # turns and joins keep it off the holes
    tracking_allowance_m: float = TRACKING_ALLOWANCE_M  # kept off the holes beyond the pad

    def __post_init__(self) -> None:
        for name in ("contact_spot_radius_m", "waypoint_spacing_m", "pad_radius_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"RasterPattern.{name} must be > 0, got {value}")
        if not (math.isfinite(self.overlap) and 0.0 <= self.overlap < 1.0):
            raise ValueError(f"RasterPattern.overlap must lie in [0, 1), got {self.overlap}")
        for name in ("margin_m", "tracking_allowance_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"RasterPattern.{name} must be >= 0, got {value}")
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
        if self.gap_size_m is not None and not (math.isfinite(self.gap_size_m)
                                                 and self.gap_size_m >= 0.0):
            raise ValueError(f"RasterPattern.gap_size_m must be >= 0, got {self.gap_size_m}")
        if not (isinstance(self.turn_waypoints, int) and self.turn_waypoints >= 1):
            raise ValueError(f"RasterPattern.turn_waypoints must be an int >= 1, got "
                             f"{self.turn_waypoints!r}")

    @property
    def step_over(self) -> float:
        """The step-over on the surface [m] (the given one, or the overlap's)."""
        if self.step_over_m is not None:
            return self.step_over_m
        return (1.0 - self.overlap) * 2.0 * self.contact_spot_radius_m

    @property
    def hole_clearance(self) -> float:
        """What turns and joins keep from a hole [m]: the pad's radius plus the tracking
        allowance, so the pad does not reach over the hole's edge, but never more than the
        margin: the passes keep the margin, and a smaller one lets the pad over it on the
        passes already."""
        return min(self.margin_m, self.pad_radius_m + self.tracking_allowance_m)

    @property
    def gap_size(self) -> float:
        """The widest scan gap finished over [m] (the given one, or the contact diameter)."""
        if self.gap_size_m is not None:
            return self.gap_size_m
        return 2.0 * self.contact_spot_radius_m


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
    cell_index: np.ndarray | None = None  # (N,) int: the cell of a pass or turn point, −1 in joins
    in_join: np.ndarray | None = None  # (N,) bool: the point is on a join between two cells
    end_trims_m: np.ndarray | None = None  # (passes, 2): start, end moved inward for a turn [m]
    gaps: tuple[RasterGap, ...] = ()  # the scan's gaps and how the raster treats them

    @property
    def n_passes(self) -> int:
        return int(self.pass_index.max()) + 1

    @property
    def n_cells(self) -> int:
        """Boustrophedon cells (snakes) of the program, joined by moves on the part."""
        return 1 if self.cell_index is None else int(self.cell_index.max()) + 1

    @property
    def filled_gaps(self) -> tuple[RasterGap, ...]:
        """The scan's gaps the passes run straight over (up to ``gap_size`` wide, or all with
        ``fill_gaps``)."""
        return tuple(gap for gap in self.gaps if gap.finished_over)

    @property
    def gap_holes(self) -> tuple[RasterGap, ...]:
        """The scan's gaps the raster goes around as holes, margin included."""
        return tuple(gap for gap in self.gaps if not gap.finished_over)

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
    spot = pattern.contact_spot_radius_m
    margin = pattern.margin_m
    edge_xy, hole_xy, gaps = region_edge(surface, pattern.gap_size, pattern.fill_gaps)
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

    def held(uu: np.ndarray, cc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        # the plan point held inside the footprint's bounding box: the line spacing is measured
        # on the surface there and does not follow a spline's continuation far past its grid
        # (a quadratic that an oblique direction's lines would otherwise reach)
        x, y = plan(uu, cc)
        return np.clip(x, x0, x1), np.clip(y, y0, y1)

    def edge(uu: np.ndarray, cc: np.ndarray) -> np.ndarray:
        return edge_xy(*plan(np.asarray(uu, dtype=float), np.asarray(cc, dtype=float)))

    U, C = np.meshgrid(u, c, indexing="ij")  # (nu, nc)
    inside = edge(U, C) >= margin
    if not inside.any():
        raise EmptyRegionError(
            f"a margin of {margin * 1e3:.1f} mm leaves no region of {workpiece.name}")
    # cumulative cross-section arc A(u, c) on the surface, from c_lo
    h = surface.height(*held(U, C))
    seg = np.sqrt(np.diff(C, axis=1) ** 2 + np.diff(h, axis=1) ** 2)
    arc = np.concatenate([np.zeros((u.size, 1)), np.cumsum(seg, axis=1)], axis=1)
    rows = np.flatnonzero(inside.any(axis=1))
    mid = rows[np.argmin(np.abs(u[rows] - 0.5 * (u[rows[0]] + u[rows[-1]])))]
    cols = np.flatnonzero(inside[mid])
    width = arc[mid, cols[-1]] - arc[mid, cols[0]]
    n_lines = int(math.floor(width / step + 1e-9)) + 1
    start = arc[mid, cols[0]] + 0.5 * (width - (n_lines - 1) * step)
    # pass k at arc position start_k(u) = A(u, c_0(u)) + k s, c_0 the first pass's plan offset
    c_first = float(np.interp(start, arc[mid], c))
    a_first = np.array([np.interp(c_first, c, arc[i]) for i in range(u.size)])

    def line_at(target: np.ndarray) -> np.ndarray:
        return np.array([np.interp(target[i], arc[i], c, left=np.nan, right=np.nan)
                         for i in range(u.size)])

    hole_clearance = pattern.hole_clearance
    held_off = None if hole_xy is None else (  # ≥ 0: the hole's clearance kept
        lambda uu, cc: hole_xy(*plan(uu, cc)) - (hole_clearance - 1e-6))

    def pieces_of(ck: np.ndarray) -> list[tuple[float, float]]:
        cc = np.nan_to_num(ck, nan=c_hi)
        dist = edge(u, cc) - margin
        dist = np.where(np.isfinite(ck), dist, -1.0)
        clear = None if held_off is None else held_off(u, cc) >= 0.0
        found = []
        for i0, i1 in pass_pieces(u, dist, spot, margin, clear):
            ua = u[i0] if i0 == 0 else _root(u[i0 - 1], u[i0], dist[i0 - 1], dist[i0])
            ub = u[i1] if i1 == u.size - 1 else _root(u[i1], u[i1 + 1], dist[i1], dist[i1 + 1])
            found.append((ua, ub))
        return found

    # lines 0 .. n_lines − 1 across the region's middle cross-section
    lines, pieces = [], []
    target = a_first.copy()
    for k in range(n_lines):
        if k > 0:  # the step along u = const that is ``step`` perpendicular to line k − 1
            target = target + step / _perpendicular_factor(surface, held, d, n, u, lines[-1])
        ck = line_at(target)
        lines.append(ck)
        pieces.append(pieces_of(ck))
    used = [k for k, line in enumerate(pieces) if line]
    if not used:
        raise EmptyRegionError(f"no pass fits in the region of {workpiece.name} left by a margin "
                               f"of {margin * 1e3:.1f} mm")
    lines, pieces = lines[used[0]:used[-1] + 1], pieces[used[0]:used[-1] + 1]
    if pattern.reverse:
        lines, pieces = lines[::-1], pieces[::-1]
    line_c = [_line_function(u, ck) for ck in lines]

    end_spacing = _turn_point_spacing(step, pattern)

    def turn_clear(pts: np.ndarray) -> bool:
        # on the part, and the hole clearance off its holes (the pad does not reach into one)
        uu, cc = pts[:, 0], pts[:, 1]
        if edge(uu, cc).min() < 0.0:
            return False
        return held_off is None or bool(held_off(uu, cc).min() >= 0.0)

    chains = _chains(cells(pieces), pieces, line_c, edge, pattern, step, spot, turn_clear)
    bounds = (u_lo, u_hi, c_lo, c_hi)
    join_clearances = sorted({margin, min(margin, spot), 0.0}, reverse=True)
    d_world = workpiece.R_world_workpiece @ np.array([d[0], d[1], 0.0])
    pass_cache: dict = {}
    join_cache: dict = {}

    def pass_points(k: int, s0: float, e0: float) -> tuple[np.ndarray, np.ndarray]:
        key = (k, s0, e0)
        if key not in pass_cache:
            lo, hi = min(s0, e0), max(s0, e0)
            pu, pc = _pass_points(workpiece, plan, u, lines[k], lo, hi,
                                  pattern.waypoint_spacing_m, end_spacing)
            pass_cache[key] = (pu[::-1], pc[::-1]) if s0 > e0 else (pu, pc)
        return pass_cache[key]

    def straight_join(p: np.ndarray, q: np.ndarray) -> np.ndarray:
        key = (tuple(p), tuple(q))
        if key not in join_cache:
            # the hole's clearance kept; without it only where the region is in pieces the pad
            # cannot move between otherwise
            poly = join_path(edge, p, q, bounds, join_clearances, held_off)
            if poly is None and held_off is not None:
                poly = join_path(edge, p, q, bounds, join_clearances)
            if poly is None:
                raise RasterGeometryError(
                    f"the region of {workpiece.name} left by a margin of "
                    f"{margin * 1e3:.1f} mm is in pieces the pad cannot move between on "
                    f"the part")
            join_cache[key] = poly
        return join_cache[key]

    def join_poly(p: np.ndarray, tp: np.ndarray, q: np.ndarray, tq: np.ndarray) -> np.ndarray:
        # the join from p (the pass there runs along tp) to q (the next along tq); where it
        # would double back along a pass (a cusp of the waypoint curve, which the time-optimal
        # plan does not solve), a half circle a step-over across turns it round instead
        key = (tuple(p), tuple(tp), tuple(q), tuple(tq))
        if key in join_cache:
            return join_cache[key]
        poly = straight_join(p, q)
        head, tail = [], []
        start, end = p, q
        if _doubles_back(tp, poly[1] - poly[0]):
            cap = _cap(p, tp, q - p, step, turn_clear)
            if cap is not None:
                head, start = cap[:-1], cap[-1]
        if _doubles_back(poly[-1] - poly[-2], tq):
            cap = _cap(q, -tq, p - q, step, turn_clear)
            if cap is not None:
                tail, end = cap[::-1][1:], cap[-1]
        if len(head) or len(tail):
            middle = straight_join(start, end)
            poly = np.vstack([*([head] if len(head) else []), middle,
                              *([tail] if len(tail) else [])])
        join_cache[key] = poly
        return poly

    def join(p: np.ndarray, tp: np.ndarray, q: np.ndarray,
             tq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return _join_points(workpiece, plan, join_poly(p, tp, q, tq),
                            pattern.waypoint_spacing_m, end_spacing)

    def assemble(program: list[_Chain]) -> dict:
        uu_parts, cc_parts, kind, p_index, cell_index, trims = [], [], [], [], [], []
        exit_point = exit_travel = None
        for cell, chain in enumerate(program):
            for j, (k, s0, e0, s_region, e_region) in enumerate(chain.passes):
                pu, pc = pass_points(k, s0, e0)
                if j == 0 and exit_point is not None:
                    ju, jc = join(exit_point, exit_travel, np.array([pu[0], pc[0]]),
                                  _unit(np.array([pu[1] - pu[0], pc[1] - pc[0]])))
                    uu_parts.append(ju)
                    cc_parts.append(jc)
                    kind.append(np.full(ju.size, _JOIN))
                    p_index.append(np.full(ju.size, -1))
                    cell_index.append(np.full(ju.size, -1))
                if j > 0:
                    tu, tc = chain.turns[j - 1]
                    uu_parts.append(tu)
                    cc_parts.append(tc)
                    kind.append(np.full(tu.size, _TURN))
                    p_index.append(np.full(tu.size, -1))
                    cell_index.append(np.full(tu.size, cell))
                uu_parts.append(pu)
                cc_parts.append(pc)
                kind.append(np.full(pu.size, _PASS))
                p_index.append(np.full(pu.size, len(trims)))
                cell_index.append(np.full(pu.size, cell))
                trims.append((abs(s0 - s_region), abs(e0 - e_region)))
                exit_point = np.array([pu[-1], pc[-1]])
                exit_travel = _unit(np.array([pu[-1] - pu[-2], pc[-1] - pc[-2]]))
        uu, cc = np.concatenate(uu_parts), np.concatenate(cc_parts)
        x, y = plan(uu, cc)
        points, normals = workpiece.surface_point(x, y)
        if pattern.hold_roll:
            travel = np.broadcast_to(d_world, points.shape)
        else:
            travel = np.gradient(points, axis=0)
        return {"uu": uu, "cc": cc, "x": x, "y": y, "kind": np.concatenate(kind),
                "path": FinishingPath.along(points, normals, travel),
                "p_index": np.concatenate(p_index), "cell_index": np.concatenate(cell_index),
                "trims": trims}

    built = assemble(_order_chains(chains, line_c))
    if len(chains) > 1:
        def mirror(chain: _Chain) -> _Chain | None:
            return _mirrored(chain, line_c, edge, pattern, step, spot, turn_clear)

        built = _unwound(chains, built, assemble, mirror, join_poly)
    x, y, kind_all = built["x"], built["y"], built["kind"]
    local = np.stack([x, y, surface.height(x, y)], axis=1)
    return RasterPath(built["path"], kind_all == _PASS, built["p_index"], local, step, d,
                      pattern, cell_index=built["cell_index"], in_join=kind_all == _JOIN,
                      end_trims_m=np.asarray(built["trims"], dtype=float).reshape(-1, 2),
                      gaps=gaps)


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
    axis = np.array([robot.tcp_jacobian_world(qi, data)[3:, -1] for qi in q])  # last joint
    along = np.sum(axis * tool_z, axis=1)
    if np.min(np.abs(along)) < _COAXIAL:
        return None
    return q[:, -1] + np.sign(along) * path_heading(raster.path)


def path_heading(path: FinishingPath) -> np.ndarray:
    """The unwrapped angle [rad] (N,) about the tool axis from the program's tool y to the
    direction of travel (the tangent of the waypoint curve the controller follows, made normal
    to the tool axis) at each waypoint: what the last joint turns on top of the program's own
    wrist angles (``run_wrist_angles``). Its span is the run's winding."""
    tool_z = path.R_world_tool[:, :, 2]
    tool_y = path.R_world_tool[:, :, 1]
    curve = waypoint_curve(path.points_world)  # the TCP's: IK put it on every point
    travel = curve(curve.x, 1)  # the tangent of the waypoint curve the controller follows
    travel -= np.sum(travel * tool_z, axis=1, keepdims=True) * tool_z
    heading = np.arctan2(np.sum(np.cross(tool_y, travel) * tool_z, axis=1),
                         np.sum(tool_y * travel, axis=1))  # tool y → travel, about tool z
    return np.unwrap(heading)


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
    what = "join" if raster.in_join is not None and raster.in_join[i] else "turn"
    return f"the {what} before pass {int(later[later >= 0][0])}"


def _perpendicular_factor(surface, held, d: np.ndarray, n: np.ndarray, u: np.ndarray,
                          ck: np.ndarray) -> np.ndarray:
    """sin of the angle between a pass's surface tangent t and the cross-section tangent b at
    each u: a step of arc δ along u = const is δ·sin(t, b) perpendicular to the pass (first
    order). In (u, c, z): t = (1, c', h_u + c' h_c), b = (0, 1, h_c). 1 where c is undefined.
    ``held``: plan → surface frame (x, y), held inside the footprint's bounding box."""
    finite = np.isfinite(ck)
    out = np.ones(u.size)
    if finite.sum() < 3:
        return out
    uu, cc = u[finite], ck[finite]
    _, h_x, h_y = surface.derivatives(*held(uu, cc))[:3]
    h_u = h_x * d[0] + h_y * d[1]
    h_c = h_x * n[0] + h_y * n[1]
    # the line's slope over a few millimetres, and a factor of at least 1/2: row-to-row
    # noise of a line (a kink off the part) must not grow from one line to the next
    width = max(1, int(round(_SLOPE_WINDOW_M / _DENSE_STEP_M)))
    kernel = np.ones(2 * width + 1) / (2 * width + 1)
    smooth = np.convolve(np.pad(cc, width, mode="edge"), kernel, mode="valid")
    slope = np.gradient(smooth, uu)
    t = np.stack([np.ones_like(uu), slope, h_u + slope * h_c], axis=1)
    b = np.stack([np.zeros_like(uu), np.ones_like(uu), h_c], axis=1)
    sin = np.linalg.norm(np.cross(t, b), axis=1) / (np.linalg.norm(t, axis=1)
                                                      * np.linalg.norm(b, axis=1))
    out[finite] = np.maximum(sin, 0.5)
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


def _line_function(u: np.ndarray, ck: np.ndarray):
    """c(u) of a pass line, held constant past its defined stretch."""
    finite = np.isfinite(ck)
    uf, cf = u[finite], ck[finite]
    return lambda uu: np.interp(uu, uf, cf)


@dataclass
class _Chain:
    """Passes joined by turns, in travel order: passes [line, start u, end u, the region's
    start u, the region's end u], turns (interior (u, c) points) between them."""

    passes: list[list]
    turns: list[tuple[np.ndarray, np.ndarray]]

    def reversed(self) -> _Chain:
        return _Chain([[k, e, s, er, sr] for k, s, e, sr, er in self.passes[::-1]],
                      [(tu[::-1], tc[::-1]) for tu, tc in self.turns[::-1]])


def _chains(cell_list, pieces, line_c, edge, pattern: RasterPattern, step: float, spot: float,
            clear) -> list[_Chain]:
    """Each cell as one or more snakes: pass j of a snake runs along +d for even j; a cell
    is split where no turn (``_fit_turn``) fits between two of its passes."""
    out = []
    for cell in cell_list:
        out += _snakes([(k, *pieces[k][i]) for k, i in cell], True, line_c, edge, pattern,
                       step, spot, clear)
    return out


def _snakes(passes: list[tuple[int, float, float]], forward_first: bool, line_c, edge,
            pattern: RasterPattern, step: float, spot: float, clear) -> list[_Chain]:
    """The ``passes`` ((line, u_start, u_end) in order) as snakes: the first along +d where
    ``forward_first``, else along −d, the next opposite, and so on; split where no turn fits
    (``_fit_turn``)."""
    out = []
    chain = None
    for k, ua, ub in passes:
        if chain is None:
            s, e = (ua, ub) if forward_first else (ub, ua)
            chain = _Chain([[k, s, e, s, e]], [])
            continue
        forward = (len(chain.passes) % 2 == 0) == forward_first
        s, e = (ua, ub) if forward else (ub, ua)
        new = [k, s, e, s, e]
        fitted = _fit_turn(chain.passes[-1], new, line_c, edge, pattern, step, spot, clear)
        if fitted is None:
            out.append(chain)
            s, e = (ua, ub) if forward_first else (ub, ua)
            chain = _Chain([[k, s, e, s, e]], [])
            continue
        (end_prev, start_new), turn = fitted
        chain.passes[-1][2] = end_prev
        new[1] = start_new
        chain.passes.append(new)
        chain.turns.append(turn)
    out.append(chain)
    return out


def _mirrored(chain: _Chain, line_c, edge, pattern: RasterPattern, step: float, spot: float,
              clear) -> _Chain | None:
    """``chain`` with every pass run the other way (its first pass along −d, entered at the
    other end), its turns fitted again; None where a turn does not fit."""
    passes = [(k, min(sr, er), max(sr, er)) for k, _, _, sr, er in chain.passes]
    first = chain.passes[0]
    out = _snakes(passes, first[4] < first[3], line_c, edge, pattern, step, spot, clear)
    return out[0] if len(out) == 1 else None


def _unit(v: np.ndarray) -> np.ndarray:
    return v / max(float(np.linalg.norm(v)), 1e-12)


def _doubles_back(travel: np.ndarray, then: np.ndarray) -> bool:
    """Whether a move along ``then`` after one along ``travel`` (plan) turns by more than
    three quarters of a half turn: a cusp of the waypoint curve."""
    return float(_unit(travel) @ _unit(then)) < -0.7


def _cap(p: np.ndarray, travel: np.ndarray, toward: np.ndarray, width: float,
         clear) -> np.ndarray | None:
    """A half circle (plan points, from ``p`` on, ends included) beyond ``p`` on the side of
    ``travel``, ``width`` across, turning toward ``toward`` (else the other side) so that the
    move leaves it along −``travel``; None where neither side is clear (``clear``)."""
    t = _unit(travel)
    left = np.array([-t[1], t[0]])
    side = 1.0 if float(left @ toward) >= 0.0 else -1.0
    phi = np.linspace(0.0, np.pi, 9)[:, None]
    for s in (side, -side):
        centre = p + 0.5 * width * s * left
        pts = centre - 0.5 * width * s * left * np.cos(phi) + 0.5 * width * t * np.sin(phi)
        if clear(pts):
            return pts
    return None


def _wrap(angle: float) -> float:
    """``angle`` [rad] in (−π, π]."""
    return float(angle - 2.0 * math.pi * math.ceil((angle - math.pi) / (2.0 * math.pi)))


def _join_length(built: dict) -> float:
    """Plan length [m] of a program's joins (the stages that touch a join point)."""
    join = built["kind"] == _JOIN
    stage = join[1:] | join[:-1]
    step = np.hypot(np.diff(built["uu"]), np.diff(built["cc"]))
    return float(step[stage].sum())


def _unwound(chains: list[_Chain], greedy: dict, assemble, mirror, join_poly) -> dict:
    """The program of several snakes whose heading winds least (``path_heading``): the greedy
    order (``_order_chains``) where its winding is within ``_WINDING_BUDGET_RAD``; else, of
    the orders of the snakes and the ways each is run (entered at any of its four corners:
    forward, backwards, and both with every pass the other way, ``mirror``), the one within
    the budget with the shortest joins, or failing that the one that winds least.

    A snake's U-turns alternate (half a turn one way, then back), so its heading stays within
    half a turn, on the side it steps to; a join adds the turns it makes. A program stays
    within about half a turn where it never moves against the way its snakes step; a join
    that must (to a cell below a finished one) costs what it turns beyond. The search
    (``_winding_orders``) estimates the winding on the plan polylines, joins included; the
    best few programs are then built and measured on their waypoint curves."""
    if _winding(greedy) <= _WINDING_BUDGET_RAD:
        return greedy
    best, best_key = greedy, (True, _winding(greedy))
    for program in _winding_orders(chains, assemble, mirror, join_poly):
        built = assemble(program)
        span = _winding(built)
        key = (False, _join_length(built)) if span <= _WINDING_BUDGET_RAD else (True, span)
        if key < best_key:
            best, best_key = built, key
    return best


def _winding(built: dict) -> float:
    heading = path_heading(built["path"])
    return float(heading.max() - heading.min())


def _headings(pts: np.ndarray) -> np.ndarray:
    """Unwrapped plan headings [rad] of the segments of a polyline (M, 2), repeated points
    dropped."""
    seg = np.diff(pts, axis=0)
    seg = seg[np.hypot(seg[:, 0], seg[:, 1]) > 1e-9]
    return np.unwrap(np.arctan2(seg[:, 1], seg[:, 0]))


def _winding_orders(chains: list[_Chain], assemble, mirror, join_poly, beam: int = 100,
                    keep: int = 6) -> list[list[_Chain]]:
    """Programs of the ``chains`` (each run any of its ways, in any order): the ``keep`` that
    wind least and the ``keep`` with the shortest joins of those within the budget, by the
    plan estimate: the heading of the program's plan polyline, each corner turned the
    shorter way (``join_poly``: a join's plan polyline). Beam search of width ``beam``."""
    options = []  # per chain, per way: (run, entry, exit, entry heading, exit heading,
    travel = {}  # lowest and highest heading relative to the entry); travel at entry, exit
    for c, chain in enumerate(chains):
        ways, ends = [], []
        mirrored = mirror(chain)
        runs = [chain, chain.reversed()]
        runs += [] if mirrored is None else [mirrored, mirrored.reversed()]
        for run in runs:
            built = assemble([run])
            pts = np.column_stack([built["uu"], built["cc"]])
            h = _headings(pts)
            ways.append((run, pts[0], pts[-1], float(h[0]), float(h[-1]),
                         float(h.min() - h[0]), float(h.max() - h[0])))
            ends.append((_unit(pts[1] - pts[0]), _unit(pts[-1] - pts[-2])))
        options.append(ways)
        for w, t in enumerate(ends):
            travel[(c, w)] = t
    # partial programs: (span, join length, ways so far, heading now, lowest, highest,
    # heading now as the plan angle, exit point)
    partial = []
    for i, ways in enumerate(options):
        for w, (_, _, out, h0, h1, lo, hi) in enumerate(ways):
            partial.append((hi - lo, 0.0, ((i, w),), h1 - h0, lo, hi, h1, out))
    for _ in range(len(chains) - 1):
        grown = []
        for _, length, order, now, lo, hi, raw, here in partial:
            used = {i for i, _ in order}
            for i, ways in enumerate(options):
                if i in used:
                    continue
                for w, (_, entry, out, h0, h1, clo, chi) in enumerate(ways):
                    poly = join_poly(here, travel[order[-1]][1], entry, travel[(i, w)][0])
                    steps = np.hypot(*np.diff(poly, axis=0).T)
                    turns = np.diff(np.concatenate([[raw], _headings(poly), [h0]]))
                    heading = now + np.cumsum([_wrap(t) for t in turns])
                    a = min(lo, float(heading.min()), heading[-1] + clo)
                    b = max(hi, float(heading.max()), heading[-1] + chi)
                    grown.append((b - a, length + float(steps.sum()), order + ((i, w),),
                                  heading[-1] + h1 - h0, a, b, h1, out))
        grown.sort(key=lambda g: (g[0], g[1]))
        partial = grown[:beam]
    within = sorted((p for p in partial if p[0] <= _WINDING_BUDGET_RAD), key=lambda p: p[1])
    picked, seen = [], set()
    for p in partial[:keep] + within[:keep]:
        if p[2] not in seen:
            seen.add(p[2])
            picked.append([options[i][w][0] for i, w in p[2]])
    return picked


def _order_chains(chains: list[_Chain], line_c) -> list[_Chain]:
    """The snakes in program order: the first line's first, then each time the nearest
    snake's nearer end (greedy), the snake run backwards where that is its end."""
    def point(k: int, uu: float) -> np.ndarray:
        return np.array([uu, float(line_c[k](uu))])

    order = [chains[0]]
    left = list(chains[1:])
    while left:
        last = order[-1].passes[-1]
        here = point(last[0], last[2])
        best = None
        for i, chain in enumerate(left):
            for backwards in (False, True):
                first = chain.passes[-1] if backwards else chain.passes[0]
                there = point(first[0], first[2] if backwards else first[1])
                gap = float(np.linalg.norm(there - here))
                if best is None or gap < best[0]:
                    best = (gap, i, backwards)
        _, i, backwards = best
        chain = left.pop(i)
        order.append(chain.reversed() if backwards else chain)
    return order


def _fit_turn(prev: list, new: list, line_c, edge, pattern: RasterPattern, step: float,
              spot: float, clear):
    """The turn from the end of pass ``prev`` to the start of pass ``new`` that ``clear``
    ((M, 2) plan points → bool) accepts: ((prev's end u, new's start u), interior
    points), None if none does. Tried in turn: the pattern's turn on the chord between the
    two ends (where they lie within a step-over of each other along the passes, or the turn
    stays in the margin band, less than half a step-over into the region); the turn
    at the farther end, the nearer pass continued along its line to it; the turn at the
    nearer end, the farther pass ended there; then both ends moved inward by half a
    step-over, a step-over, two, ... while both passes stay a spot radius long."""
    k0, s0, e0 = prev[0], prev[1], prev[2]
    k1, s1, e1 = new[0], new[1], new[2]
    sigma = 1.0 if e0 >= s0 else -1.0
    c0, c1 = line_c[k0], line_c[k1]
    a = np.array([e0, float(c0(e0))])
    b = np.array([s1, float(c1(s1))])
    h = 1e-4
    travel = np.array([sigma, sigma * (float(c0(e0)) - float(c0(e0 - sigma * h))) / h])
    m = pattern.turn_waypoints

    chord = _chord_turn(a, b, travel, pattern, _CHECK_POINTS)
    if clear(chord):
        # the chord about across the passes, or a turn that stays in the margin band
        inside = edge(chord[:, 0], chord[:, 1]).max() - pattern.margin_m
        if abs(e0 - s1) <= step or inside <= 0.5 * step:
            pts = _chord_turn(a, b, travel, pattern, m)
            return (e0, s1), (pts[:, 0], pts[:, 1])
    far = sigma * max(sigma * e0, sigma * s1)
    near = sigma * min(sigma * e0, sigma * s1)
    candidates = [far, near]
    shift = 0.5 * step
    while True:
        um = near - sigma * shift
        if sigma * (um - s0) < spot or sigma * (um - e1) < spot:
            break
        candidates.append(um)
        shift *= 2.0
    spacing = _turn_point_spacing(step, pattern)
    for um in candidates:
        end0 = e0 if sigma * e0 <= sigma * um else um
        start1 = s1 if sigma * s1 <= sigma * um else um
        dense = _aligned_turn(end0, start1, um, c0, c1, sigma, pattern)
        if clear(dense):
            return (end0, start1), _resample(dense, m, spacing)
    return None


def _aligned_turn(end0: float, start1: float, um: float, c0, c1, sigma: float,
                  pattern: RasterPattern) -> np.ndarray:
    """Dense plan points (u, c) from (end0, c0(end0)) to (start1, c1(start1)), ends
    included: along line 0 to u = um, the pattern's turn across to line 1 there, back along
    line 1."""
    def leg(ua: float, ub: float, line) -> np.ndarray:
        count = max(2, int(math.ceil(abs(ub - ua) / _DENSE_STEP_M)) + 1)
        uu = np.linspace(ua, ub, count)
        return np.column_stack([uu, line(uu)])

    a = np.array([um, float(c0(um))])
    b = np.array([um, float(c1(um))])
    cap = _chord_turn(a, b, np.array([sigma, 0.0]), pattern, _CHECK_POINTS)
    return np.vstack([leg(end0, um, c0), cap, leg(um, start1, c1)])


def _resample(dense: np.ndarray, m: int, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """Interior points of the dense turn at equal arc length: at least ``m``, at most
    ``spacing`` [m] apart."""
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(dense, axis=0), axis=1))])
    count = max(m, int(math.ceil(s[-1] / spacing - 1e-9)) - 1)
    t = s[-1] * np.arange(1, count + 1) / (count + 1)
    return np.interp(t, s, dense[:, 0]), np.interp(t, s, dense[:, 1])


def _join_points(workpiece: Workpiece, plan, poly: np.ndarray, spacing_m: float,
                 end_spacing_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Interior plan points (u, c) of a join along the polyline ``poly`` (M, 2): its corners,
    points at most ``spacing_m`` apart on the surface, graded toward both ends from
    ``end_spacing_m`` as on a pass."""
    dense = [poly[0][None]]
    for p, q in zip(poly[:-1], poly[1:], strict=True):
        count = max(2, int(math.ceil(np.linalg.norm(q - p) / _DENSE_STEP_M)) + 1)
        t = np.linspace(0.0, 1.0, count)[1:, None]
        dense.append(p[None] + t * (q - p)[None])
    dense = np.vstack(dense)
    pts, _ = workpiece.surface_point(*plan(dense[:, 0], dense[:, 1]))
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    if s[-1] <= 0.0:
        return np.empty(0), np.empty(0)
    count = max(2, int(math.ceil(s[-1] / spacing_m - 1e-9)) + 1)
    arc = np.linspace(0.0, s[-1], count)
    ends = end_spacing_m * _GRADING ** np.arange(0, 32)
    ends = ends[ends < 0.5 * s[-1] / (count - 1)]
    plan_len = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(poly, axis=0), axis=1))])
    dense_len = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(dense, axis=0),
                                                                axis=1))])
    corners = np.interp(plan_len[1:-1], dense_len, s)
    arc = np.unique(np.concatenate([arc, ends, s[-1] - ends, corners]))
    arc = arc[(arc > 1e-6) & (arc < s[-1] - 1e-6)]
    return np.interp(arc, s, dense[:, 0]), np.interp(arc, s, dense[:, 1])


def _chord_turn(a: np.ndarray, b: np.ndarray, travel: np.ndarray, pattern: RasterPattern,
                m: int) -> np.ndarray:
    """``m`` interior plan points (m, 2) of the pattern's turn from ``a`` to ``b`` on their
    chord, beyond the pass end (on the side of ``travel``, the finished pass's direction)."""
    chord = b - a
    diameter = float(np.linalg.norm(chord))
    e_chord = chord / diameter
    out = np.array([-e_chord[1], e_chord[0]])
    if out @ travel < 0.0:
        out = -out
    if pattern.turn == "semicircle":
        phi = np.pi * np.arange(1, m + 1) / (m + 1)
        centre = 0.5 * (a + b)
        return centre - 0.5 * diameter * np.cos(phi)[:, None] * e_chord \
            + 0.5 * diameter * np.sin(phi)[:, None] * out
    # "u": legs of half the chord along the travel, then the half circle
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
    return pts
