"""The raster's region: holes, scan gaps, pass pieces, boustrophedon cells and the joins.

All in the raster's plan coordinates (u along the pass direction d, c across it, the part's
surface frame rotated; ``raster``):

- **Region edge**: the signed distance to the edge of the part's footprint, and to every gap
  of a scan that is kept as a hole (``region_edge``: a gap wider than the pattern's
  ``gap_size_m`` unless ``fill_gaps``); the smaller gaps are finished over and listed
  (``RasterGap``).
- **Pass pieces**: where a pass line lies in the region (edge distance ≥ the margin). A dip
  below the margin shorter than the contact spot's radius that stays above half the margin
  (the ragged edge of a sampled footprint, a pass grazing a corner), and keeps the raster's
  clearance from the holes, does not split a pass; a piece shorter than the spot radius is
  dropped (its neighbours' spots cover it).
- **Cells**: consecutive pass lines whose pieces continue one another one to one
  (``cells``); each cell is a snake of its own.
- **Joins**: from the end of one cell to the start of the next, in contact along the part:
  the straight move where it keeps the clearance from the region's edge, else the shortest
  path on a grid of the region (Dijkstra, then shortened), at the margin, then closer to the
  edge where the region left by the margin is in pieces, keeping a clearance from the holes
  at every level where one is given (``join_path``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.ndimage as ndi
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra

from planners.parts.footprint import GridFootprint
from planners.parts.scan_gaps import filled_gaps
from planners.parts.surface import HeightSurface

EdgeFunction = Callable[[np.ndarray, np.ndarray], np.ndarray]

_JOIN_GRID_M = 2e-3  # node spacing of the join's shortest-path grid
_SEGMENT_STEP_M = 5e-4  # sampling of a straight move checked against the clearance


@dataclass(frozen=True)
class RasterGap:
    """A gap of a scanned part (``planners.parts.scan_gaps``) as the raster treats it: centre
    (x, y) [m] in the surface frame, size (the diameter of the largest disc inside it) [m],
    and whether the raster finishes over it (``finished_over``) or goes around it as a hole."""

    centre_m: tuple[float, float]
    diameter_m: float
    finished_over: bool


def region_edge(surface: HeightSurface, gap_size_m: float, fill_gaps: bool
                ) -> tuple[EdgeFunction, EdgeFunction | None, tuple[RasterGap, ...]]:
    """The region's signed edge distance (x, y) → [m] (> 0 inside; module docstring), the
    distance to its holes alone (None without holes: a closed form, or a footprint without
    enclosed holes) and the part's gaps as the raster treats them."""
    gaps = filled_gaps(surface)
    report = tuple(RasterGap(g.centre_m, g.diameter_m, fill_gaps or g.diameter_m <= gap_size_m)
                   for g in gaps)
    mask = getattr(surface, "footprint", None)
    if mask is None:
        return surface.edge_distance_m, None, report
    mask = np.asarray(mask, dtype=bool).copy()
    edge = surface.edge_distance_m
    kept = [g for g, r in zip(gaps, report, strict=True) if not r.finished_over]
    for gap in kept:
        mask &= ~gap.nodes
    if kept:
        edge = GridFootprint(surface.x_m, surface.y_m, mask).edge_distance_m
    holes = ndi.binary_fill_holes(mask) & ~mask
    if not holes.any():
        return edge, None, report
    return edge, _distance_to(holes, surface.x_m, surface.y_m), report


def _distance_to(nodes: np.ndarray, x_m: np.ndarray, y_m: np.ndarray) -> EdgeFunction:
    """(x, y) → the distance [m] to the edge of the (ny, nx) hole ``nodes`` on the grid
    (x_m, y_m), bilinear between the nodes. The edge is taken at the part's nodes around the
    hole, its eight neighbours (0 there and on the hole; square at a hole's corner): the hole
    reaches somewhere between its last nodes and the part's first, and the distance to its
    nodes alone would place a point up to a node spacing (more at a corner) farther from it
    than it may be."""
    dx, dy = float(x_m[1] - x_m[0]), float(y_m[1] - y_m[0])
    rim = ndi.binary_dilation(nodes, structure=np.ones((3, 3), dtype=bool))
    field = ndi.distance_transform_edt(~rim, sampling=(dy, dx))

    def distance(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        col = (x - x_m[0]) / dx
        row = (y - y_m[0]) / dy
        return ndi.map_coordinates(field, [row.ravel(), col.ravel()], order=1,
                                   mode="nearest").reshape(x.shape)

    return distance


def pass_pieces(u: np.ndarray, dist: np.ndarray, spot_radius_m: float,
                margin_m: float, clear: np.ndarray | None = None) -> list[tuple[int, int]]:
    """Index ranges (i0, i1) of the dense samples ``u`` where ``dist`` (edge distance − margin
    [m], −∞ where the pass line is undefined) ≥ 0: the pieces of one pass (module
    docstring). ``clear`` (bool, per sample): where a dip may go (the holes' clearance kept);
    None: anywhere."""
    good = dist >= 0.0
    if not good.any():
        return []
    edges = np.diff(np.concatenate([[0], good.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    runs = [[int(starts[0]), int(ends[0])]]
    for a, b in zip(starts[1:], ends[1:], strict=True):
        gap = slice(runs[-1][1] + 1, int(a))
        short = u[int(a)] - u[runs[-1][1]] <= spot_radius_m
        if short and dist[gap].min() >= -0.5 * margin_m and (clear is None
                                                              or clear[gap].all()):
            runs[-1][1] = int(b)
        else:
            runs.append([int(a), int(b)])
    return [(a, b) for a, b in runs if u[b] - u[a] >= spot_radius_m]


def cells(pieces: list[list[tuple[float, float]]]) -> list[list[tuple[int, int]]]:
    """Boustrophedon cells of the pass pieces (``pieces[k]``: the (u_start, u_end) of line
    k's pieces, in the lines' order): lists of (line, piece) on consecutive lines, a piece
    continuing the cell of the piece before it where they overlap along u and neither
    overlaps another piece of the other line."""
    out: list[list[tuple[int, int]]] = []
    open_cells: dict[int, int] = {}  # piece of the previous line -> its cell
    for k, line in enumerate(pieces):
        previous = pieces[k - 1] if k > 0 and open_cells else []
        overlap = [[j for j, (a, b) in enumerate(previous) if min(b, ub) > max(a, ua)]
                   for ua, ub in line]
        now: dict[int, int] = {}
        for i, above in enumerate(overlap):
            if len(above) == 1 and above[0] in open_cells \
                    and sum(above[0] in o for o in overlap) == 1:
                cell = open_cells[above[0]]
                out[cell].append((k, i))
            else:
                cell = len(out)
                out.append([(k, i)])
            now[i] = cell
        open_cells = now
    return out


def segment_clear(edge: Callable[[np.ndarray, np.ndarray], np.ndarray], p: np.ndarray,
                  q: np.ndarray, clearance_m: float) -> bool:
    """Whether the straight move p → q (plan (u, c) [m]) keeps ``edge`` ≥ ``clearance_m``."""
    n = max(2, int(math.ceil(np.linalg.norm(q - p) / _SEGMENT_STEP_M)) + 1)
    t = np.linspace(0.0, 1.0, n)[:, None]
    pts = p[None] + t * (q - p)[None]
    return bool(edge(pts[:, 0], pts[:, 1]).min() >= clearance_m)


def join_path(edge: Callable[[np.ndarray, np.ndarray], np.ndarray], p: np.ndarray,
              q: np.ndarray, bounds: tuple[float, float, float, float],
              clearances_m: list[float], held_off: EdgeFunction | None = None
              ) -> np.ndarray | None:
    """A polyline (M, 2) in plan (u, c) from ``p`` to ``q`` that keeps ``edge`` (plan → signed
    edge distance [m]) ≥ the first of ``clearances_m`` it can (module docstring), and
    ``held_off`` (plan → [m]: ≥ 0 where the holes' clearance is kept) ≥ 0 at every level;
    None if it cannot keep even the last one. ``bounds``: (u_lo, u_hi, c_lo, c_hi) of the
    search grid."""
    u_lo, u_hi, c_lo, c_hi = bounds
    gu = np.arange(u_lo, u_hi + _JOIN_GRID_M, _JOIN_GRID_M)
    gc = np.arange(c_lo, c_hi + _JOIN_GRID_M, _JOIN_GRID_M)
    U, C = np.meshgrid(gu, gc, indexing="ij")
    dist = edge(U, C)
    off = None if held_off is None else held_off(U, C)

    def kept(level: float) -> EdgeFunction:
        # ≥ level exactly where edge ≥ level and the holes' clearance is kept
        if held_off is None:
            return edge
        return lambda u, c: np.minimum(edge(u, c), held_off(u, c) + level)

    for clearance in clearances_m:
        tol = clearance - 1e-6
        level = min(tol, _end_level(edge, p, q))
        if segment_clear(kept(level), p, q, level):
            return np.array([p, q])
        free = dist >= clearance
        if off is not None:
            free &= off >= 0.0
        if not free.any():
            continue
        path = _grid_path(free, gu, gc, p, q)
        if path is None:
            continue
        level = clearance - min(_JOIN_GRID_M, 0.5 * clearance)
        return _shorten(kept(level), np.vstack([p, path, q]), level)
    return None


def _end_level(edge, p: np.ndarray, q: np.ndarray) -> float:
    """The clearance a straight move can keep at best: that of its two ends."""
    return float(min(edge(np.array([p[0]]), np.array([p[1]]))[0],
                     edge(np.array([q[0]]), np.array([q[1]]))[0]))


def _grid_path(free: np.ndarray, gu: np.ndarray, gc: np.ndarray, p: np.ndarray,
               q: np.ndarray) -> np.ndarray | None:
    """Nodes (M, 2) of the shortest 8-connected path over the ``free`` nodes from the free
    node nearest ``p`` to the one nearest ``q``; None if they are not connected."""
    nu, nc = free.shape
    index = -np.ones(free.shape, dtype=np.int64)
    index[free] = np.arange(int(free.sum()))
    rows, cols, weights = [], [], []
    for du, dc in ((1, 0), (0, 1), (1, 1), (1, -1)):
        (ia, ib), (ja, jb) = _shifted(nu, du), _shifted(nc, dc)
        a, b = index[ia, ja], index[ib, jb]
        both = (a >= 0) & (b >= 0)
        rows.append(a[both])
        cols.append(b[both])
        weights.append(np.full(int(both.sum()), math.hypot(du, dc) * _JOIN_GRID_M))
    count = int(free.sum())
    graph = sp.csr_matrix((np.concatenate(weights), (np.concatenate(rows),
                                                     np.concatenate(cols))), shape=(count, count))
    nodes = np.argwhere(free)
    coords = np.column_stack([gu[nodes[:, 0]], gc[nodes[:, 1]]])
    start = int(np.argmin(np.sum((coords - p) ** 2, axis=1)))
    goal = int(np.argmin(np.sum((coords - q) ** 2, axis=1)))
    _, pred = dijkstra(graph, directed=False, indices=start, return_predecessors=True)
    if goal != start and pred[goal] < 0:
        return None
    chain = [goal]
    while chain[-1] != start:
        chain.append(int(pred[chain[-1]]))
    return coords[chain[::-1]]


def _shifted(n: int, d: int) -> tuple[slice, slice]:
    """Slices of an axis of ``n`` nodes that pair node i with node i + d."""
    return (slice(0, n - d), slice(d, n)) if d >= 0 else (slice(-d, n), slice(0, n + d))


def _shorten(edge, poly: np.ndarray, clearance_m: float) -> np.ndarray:
    """``poly`` with the corners dropped that straight moves keeping ``clearance_m`` can cut
    (greedy, from the start)."""
    out, i = [poly[0]], 0
    while i < len(poly) - 1:
        j = len(poly) - 1
        while j > i + 1 and not segment_clear(edge, poly[i], poly[j], clearance_m):
            j -= 1
        out.append(poly[j])
        i = j
    return np.array(out)
