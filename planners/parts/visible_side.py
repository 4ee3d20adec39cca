"""The side of a mesh seen from the approach direction, sampled as a height grid.

Rays along −z of the surface frame, one per node of a grid over the mesh's footprint (node
spacing ``MeshSampling.spacing_m``; nodes at cell centres, so no ray grazes a wall on the
footprint's bounding box), keep their first hits (a rasterization of the faces on the
node grid, ``_first_hits``). The hit face gives the height exactly (its plane, in float64) and
the slope. A node is *bad* where its face is steeper than ``max_slope_rad`` or where the
height jumps to its neighbour by more than the two faces' slopes explain (a step, a wall the
rays slip past, the rim of an overhang): bad nodes connected to the footprint's outside or
to the grid's border are a rim, trimmed from the footprint (the edge of a cylinder seen
side-on, a fillet); bad nodes enclosed by good ones are walls inside the region and raise
``NotAHeightFunctionError``, as does a footprint split into several large regions. Ray misses
enclosed by hits up to ``fill_hole_cells`` wide are filled (rays through shared edges).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.ndimage as ndi

from planners.parts.errors import (
    NonManifoldMeshError,
    NotAHeightFunctionError,
    NoVisibleSurfaceError,
)
from planners.parts.footprint import enclosed_holes


@dataclass(frozen=True)
class MeshSampling:
    """How a mesh's visible side is sampled (module docstring). ``spacing_m`` None: half the
    median edge length, clipped to [``min_spacing_m``, ``max_spacing_m``] and coarsened to at
    most ``max_nodes_per_side`` nodes a side."""

    spacing_m: float | None = None
    min_spacing_m: float = 0.5e-3
    max_spacing_m: float = 5e-3
    max_nodes_per_side: int = 600
    max_slope_rad: float = math.radians(60.0)  # steeper than this: no height function
    jump_tolerance_cells: float = 0.5  # unexplained height change between neighbours [cells]
    fill_hole_cells: float = 3.0  # ray misses up to this wide are filled [cells]
    max_split_fraction: float = 0.05  # a second region larger than this: the part is split

    def __post_init__(self) -> None:
        if self.spacing_m is not None and not (np.isfinite(self.spacing_m)
                                               and self.spacing_m > 0.0):
            raise ValueError(f"MeshSampling.spacing_m must be positive, got {self.spacing_m}")
        if not 0.0 < self.min_spacing_m <= self.max_spacing_m:
            raise ValueError("MeshSampling needs 0 < min_spacing_m <= max_spacing_m")
        if self.max_nodes_per_side < 8:
            raise ValueError("MeshSampling.max_nodes_per_side must be >= 8")
        if not 0.0 < self.max_slope_rad < 0.5 * math.pi:
            raise ValueError("MeshSampling.max_slope_rad must lie in (0, pi/2)")
        for name in ("jump_tolerance_cells", "fill_hole_cells", "max_split_fraction"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"MeshSampling.{name} must be positive")


@dataclass(frozen=True, eq=False)
class VisibleSide:
    """Heights ``z_m`` (ny, nx) [m] of the visible side at (``x_m``, ``y_m``) in the surface
    frame, NaN off the ``footprint`` (ny, nx), with counts for reports."""

    x_m: np.ndarray
    y_m: np.ndarray
    z_m: np.ndarray
    footprint: np.ndarray
    rays: int
    trimmed_nodes: int


def _node_axis(low: float, high: float, spacing: float) -> np.ndarray:
    n = max(8, int(math.ceil((high - low) / spacing)))
    return low + (np.arange(n) + 0.5) * (high - low) / n


def _first_hits(vertices: np.ndarray, faces: np.ndarray, x: np.ndarray, y: np.ndarray,
                count_every: int | None) -> tuple[np.ndarray, np.ndarray | None]:
    """Per node of the grid (``x`` (nx,), ``y`` (ny,), evenly spaced) the face of the first hit
    of a ray along −z (-1: none); with ``count_every``, also the number of distinct crossings
    (heights) of the rays of every ``count_every``-th node along x and y.

    Rays along −z through a regular grid are a rasterization: each face's x-y bounding box
    gives, by arithmetic, the nodes it may cover, and a barycentric test (inclusive to 1e-12,
    so a ray through a shared edge hits both faces, never neither) keeps those it does, with
    the height of the face's plane there. Faces seen edge-on (vertical walls) cover no node.
    """
    tri = vertices[faces]  # (F, 3, 3)
    x0, dx, y0, dy = float(x[0]), float(x[1] - x[0]), float(y[0]), float(y[1] - y[0])
    lo, hi = tri[:, :, :2].min(axis=1), tri[:, :, :2].max(axis=1)
    ix_lo = np.maximum(np.ceil((lo[:, 0] - x0) / dx - 1e-9), 0).astype(np.int64)
    ix_hi = np.minimum(np.floor((hi[:, 0] - x0) / dx + 1e-9), x.size - 1).astype(np.int64)
    iy_lo = np.maximum(np.ceil((lo[:, 1] - y0) / dy - 1e-9), 0).astype(np.int64)
    iy_hi = np.minimum(np.floor((hi[:, 1] - y0) / dy + 1e-9), y.size - 1).astype(np.int64)
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    det = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (c[:, 0] - a[:, 0]) * (b[:, 1] - a[:, 1])
    area_scale = np.maximum(np.abs(hi - lo).max(axis=1), 1e-300) ** 2
    wide = np.maximum(ix_hi - ix_lo + 1, 0)
    tall = np.maximum(iy_hi - iy_lo + 1, 0)
    counts = np.where(np.abs(det) > 1e-12 * area_scale, wide * tall, 0)
    face = np.repeat(np.arange(len(faces)), counts)
    offset = np.arange(face.size) - np.repeat(np.cumsum(counts) - counts, counts)
    ix = ix_lo[face] + offset % wide[face]
    iy = iy_lo[face] + offset // wide[face]
    px, py = x0 + ix * dx, y0 + iy * dy
    af, bf, cf, df = a[face], b[face], c[face], det[face]
    u = ((px - af[:, 0]) * (cf[:, 1] - af[:, 1]) - (cf[:, 0] - af[:, 0]) * (py - af[:, 1])) / df
    v = ((bf[:, 0] - af[:, 0]) * (py - af[:, 1]) - (px - af[:, 0]) * (bf[:, 1] - af[:, 1])) / df
    covered = (u >= -1e-12) & (v >= -1e-12) & (u + v <= 1.0 + 1e-12)
    face, node = face[covered], (iy * x.size + ix)[covered]
    u, v = u[covered], v[covered]
    z = af[covered, 2] + u * (bf[covered, 2] - af[covered, 2]) + v * (cf[covered, 2]
                                                                      - af[covered, 2])
    order = np.lexsort((z, node))  # by node, then height
    node, face, z = node[order], face[order], z[order]
    first = np.full(x.size * y.size, -1, dtype=np.int64)
    last_of_node = np.ones(node.size, dtype=bool)
    last_of_node[:-1] = node[1:] != node[:-1]
    first[node[last_of_node]] = face[last_of_node]  # the highest hit: the first from above
    first = first.reshape(y.size, x.size)
    if count_every is None:
        return first, None
    distinct = np.ones(node.size, dtype=bool)  # one crossing per height, not per face
    distinct[1:] = (node[1:] != node[:-1]) | (np.abs(z[1:] - z[:-1]) > 1e-7)
    crossings = np.bincount(node[distinct], minlength=x.size * y.size).reshape(y.size, x.size)
    return first, crossings[::count_every, ::count_every]


def visible_side(vertices_m: np.ndarray, faces: np.ndarray, source: str | Path, *,
                 solid: bool, boundary_edges: int = 0,
                 sampling: MeshSampling = MeshSampling()) -> VisibleSide:  # noqa: B008
    """The side of the mesh (``vertices_m`` (V, 3) [m] in the surface frame, ``faces`` (F, 3))
    seen from +z, as heights on a grid (module docstring); named errors (naming ``source``)
    for no visible side or no height function. ``solid``: the mesh is a closed solid (an open
    one that rays cross twice is a broken solid, ``NonManifoldMeshError``)."""
    vertices = np.asarray(vertices_m, dtype=float)
    faces = np.asarray(faces, dtype=np.int64)
    tri = vertices[faces]
    if sampling.spacing_m is None:
        edges = np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=-1)
        spacing = float(np.clip(0.5 * np.median(edges), sampling.min_spacing_m,
                                sampling.max_spacing_m))
    else:
        spacing = float(sampling.spacing_m)
    (x_lo, y_lo), (x_hi, y_hi) = vertices[:, :2].min(axis=0), vertices[:, :2].max(axis=0)
    if not min(x_hi - x_lo, y_hi - y_lo) > 0.0:
        raise NoVisibleSurfaceError(source, "the mesh is seen edge-on from the approach "
                                            "direction: it covers no area across it")
    spacing = max(spacing, max(x_hi - x_lo, y_hi - y_lo) / sampling.max_nodes_per_side)
    x, y = _node_axis(x_lo, x_hi, spacing), _node_axis(y_lo, y_hi, spacing)
    dx, dy = x[1] - x[0], y[1] - y[0]
    X, Y = np.meshgrid(x, y)
    face, crossings = _first_hits(vertices, faces, x, y, None if solid else 4)
    hit = face >= 0
    if not hit.any():
        raise NoVisibleSurfaceError(source, "no face of the mesh is seen from the approach "
                                            "direction")
    if crossings is not None and np.median(crossings[crossings > 0]) >= 2:
        raise NonManifoldMeshError(source, f"the mesh encloses a volume (rays cross it twice) "
                                           f"but is not watertight: {boundary_edges} boundary "
                                           "edges; repair it into a closed solid")

    # Heights from the hit faces' planes, slopes from their normals (turned to face +z).
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-300)
    n = np.where(hit[..., None], normals[np.where(hit, face, 0)], [0.0, 0.0, 1.0])
    n *= np.where(n[..., 2:3] < 0.0, -1.0, 1.0)
    steep = hit & (n[..., 2] < math.cos(sampling.max_slope_rad))
    nz = np.maximum(n[..., 2], 1e-12)
    p0 = tri[np.where(hit, face, 0), 0]
    z = p0[..., 2] - (n[..., 0] * (X - p0[..., 0]) + n[..., 1] * (Y - p0[..., 1])) / nz
    gx, gy = -n[..., 0] / nz, -n[..., 1] / nz
    good = hit & ~steep
    tolerance = sampling.jump_tolerance_cells * min(dx, dy)
    jump = np.zeros_like(hit)
    pairs = good[:, 1:] & good[:, :-1]
    off = pairs & (np.abs(np.diff(z, axis=1) - 0.5 * (gx[:, 1:] + gx[:, :-1]) * dx) > tolerance)
    jump[:, 1:] |= off
    jump[:, :-1] |= off
    pairs = good[1:, :] & good[:-1, :]
    off = pairs & (np.abs(np.diff(z, axis=0) - 0.5 * (gy[1:, :] + gy[:-1, :]) * dy) > tolerance)
    jump[1:, :] |= off
    jump[:-1, :] |= off
    bad = steep | jump

    # Bad nodes reaching the outside or the border are a rim; enclosed ones a wall.
    labels, _ = ndi.label(bad | ~hit)
    border = np.zeros_like(hit)
    border[[0, -1], :] = border[:, [0, -1]] = True
    rim_labels = np.unique(labels[(~hit | border) & (labels > 0)])
    wall = bad & ~np.isin(labels, rim_labels)
    if wall.any():
        nodes = np.argwhere(wall)
        iy, ix = nodes[np.argmin(np.sum((nodes - nodes.mean(axis=0)) ** 2, axis=1))]
        where = (float(x[ix]), float(y[iy]))
        what = (f"faces steeper than {math.degrees(sampling.max_slope_rad):.0f} deg"
                if (steep & wall).any() else
                f"a step or an overhang (the height changes by {tolerance * 1e3:.2g} mm more "
                f"than the slopes explain between samples {min(dx, dy) * 1e3:.2g} mm apart)")
        raise NotAHeightFunctionError(
            source, f"the side seen from the approach direction is no height function: {what} "
                    f"inside the region, around surface-frame (x, y) = ({where[0]:.4f}, "
                    f"{where[1]:.4f}) m")
    usable = good & ~jump
    if not usable.any():
        raise NoVisibleSurfaceError(
            source, f"every face seen from the approach direction is steeper than "
                    f"{math.degrees(sampling.max_slope_rad):.0f} deg")
    labels, count = ndi.label(usable)
    sizes = np.bincount(labels.ravel())[1:]
    largest = int(np.argmax(sizes)) + 1
    if count > 1 and np.sort(sizes)[-2] > sampling.max_split_fraction * sizes.max():
        raise NotAHeightFunctionError(
            source, f"the side seen from the approach direction splits into {count} separate "
                    "regions (steep walls or steps between them)")
    footprint = labels == largest
    for hole in enclosed_holes(footprint, x, y):
        if hole.diameter_m <= sampling.fill_hole_cells * max(dx, dy):
            footprint |= hole.nodes
    return VisibleSide(x, y, np.where(footprint & hit, z, np.nan), footprint, int(X.size),
                       int((hit & ~footprint).sum()))
