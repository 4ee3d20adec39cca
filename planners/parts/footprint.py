"""Where a sampled surface exists: a mask on a regular node grid, its edge distance and holes.

The footprint is the set of grid nodes that carry the part's surface. Its edge passes through
the outermost footprint nodes (a conservative edge: never past the data), and the signed
distance to it in the x-y plane comes from scipy's Euclidean distance transform at the nodes,
interpolated bilinearly between them (within about one cell of the true distance) and
continued as the distance to the grid's rectangle outside it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.ndimage as ndi


@dataclass(frozen=True)
class Hole:
    """An enclosed region of nodes without data: its centre (x, y) [m], the diameter of the
    largest disc inside it [m] and its (ny, nx) node mask."""

    centre_m: tuple[float, float]
    diameter_m: float
    nodes: np.ndarray = field(repr=False)


def grid_spacing(x_m: np.ndarray, y_m: np.ndarray) -> tuple[float, float]:
    """(dx, dy) [m] of evenly spaced, strictly increasing node axes; ``ValueError`` if not."""
    spacing = []
    for name, axis in (("x", x_m), ("y", y_m)):
        axis = np.asarray(axis, dtype=float)
        if axis.ndim != 1 or axis.size < 2 or not np.all(np.isfinite(axis)):
            raise ValueError(f"the {name} axis must be a finite 1-D array of >= 2 nodes")
        steps = np.diff(axis)
        step = float(steps.mean())
        if not step > 0.0 or np.abs(steps - step).max() > 1e-6 * step:
            raise ValueError(f"the {name} axis must be strictly increasing and evenly spaced")
        spacing.append(step)
    return spacing[0], spacing[1]


def enclosed_holes(data: np.ndarray, x_m: np.ndarray, y_m: np.ndarray) -> list[Hole]:
    """The holes of the (ny, nx) ``data`` mask: connected regions without data that do not
    reach the grid's border (4-connected), largest first."""
    data = np.asarray(data, dtype=bool)
    holes = ndi.binary_fill_holes(data) & ~data
    labels, count = ndi.label(holes)
    if count == 0:
        return []
    dx, dy = grid_spacing(x_m, y_m)
    inner = ndi.distance_transform_edt(holes, sampling=(dy, dx))
    found = []
    for index, region in enumerate(ndi.find_objects(labels), start=1):
        nodes = labels == index
        depth = np.where(nodes[region], inner[region], 0.0)
        iy, ix = np.unravel_index(int(np.argmax(depth)), depth.shape)
        iy += region[0].start
        ix += region[1].start
        found.append(Hole((float(x_m[ix]), float(y_m[iy])), 2.0 * float(depth.max()), nodes))
    return sorted(found, key=lambda hole: -hole.diameter_m)


@dataclass(frozen=True, eq=False)
class GridFootprint:
    """The footprint as a (ny, nx) node ``mask`` over the axes ``x_m`` (nx,), ``y_m`` (ny,)
    [m], evenly spaced (module docstring)."""

    x_m: np.ndarray
    y_m: np.ndarray
    mask: np.ndarray

    def __post_init__(self) -> None:
        x = np.asarray(self.x_m, dtype=float)
        y = np.asarray(self.y_m, dtype=float)
        mask = np.asarray(self.mask, dtype=bool)
        dx, dy = grid_spacing(x, y)
        if mask.shape != (y.size, x.size):
            raise ValueError(f"the footprint mask must have shape (ny, nx) = {(y.size, x.size)}, "
                             f"got {mask.shape}")
        if not mask.any():
            raise ValueError("the footprint mask has no node")
        # Distances at the nodes: a False border makes the grid's own edge an edge too.
        padded = np.pad(mask, 1, constant_values=False)
        inside = ndi.distance_transform_edt(padded, sampling=(dy, dx))[1:-1, 1:-1]
        outside = ndi.distance_transform_edt(~mask, sampling=(dy, dx))
        signed = np.where(mask, np.maximum(inside - min(dx, dy), 0.0), -outside)
        object.__setattr__(self, "x_m", x)
        object.__setattr__(self, "y_m", y)
        object.__setattr__(self, "mask", mask)
        object.__setattr__(self, "_spacing", (dx, dy))
        object.__setattr__(self, "_signed", signed)

    @property
    def spacing_m(self) -> tuple[float, float]:
        """(dx, dy) of the node grid [m]."""
        return self._spacing

    @property
    def bounds_m(self) -> tuple[float, float, float, float]:
        """(x_min, x_max, y_min, y_max) of the footprint's nodes [m]."""
        cols = np.flatnonzero(self.mask.any(axis=0))
        rows = np.flatnonzero(self.mask.any(axis=1))
        return (float(self.x_m[cols[0]]), float(self.x_m[cols[-1]]), float(self.y_m[rows[0]]),
                float(self.y_m[rows[-1]]))

    def edge_distance_m(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Signed distance [m] from (x, y) to the footprint's edge: > 0 inside."""
        x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        dx, dy = self._spacing
        col = np.clip((x - self.x_m[0]) / dx, 0.0, self.x_m.size - 1.0)
        row = np.clip((y - self.y_m[0]) / dy, 0.0, self.y_m.size - 1.0)
        at_grid = ndi.map_coordinates(self._signed, [row.ravel(), col.ravel()], order=1,
                                      mode="nearest").reshape(x.shape)
        beyond = np.hypot(np.maximum(self.x_m[0] - x, 0.0) + np.maximum(x - self.x_m[-1], 0.0),
                          np.maximum(self.y_m[0] - y, 0.0) + np.maximum(y - self.y_m[-1], 0.0))
        return at_grid - beyond
