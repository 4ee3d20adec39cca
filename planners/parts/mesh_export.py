"""A height surface as a triangle mesh (to export a built-in part, or to make test data)."""

from __future__ import annotations

from typing import Any

import numpy as np

from planners.parts.surface import HeightSurface


def grid_mesh(surface: HeightSurface, nodes: tuple[int, int], solid: bool,
              base_z_m: float = -0.02) -> Any:
    """The surface over its bounding rectangle as a triangulated grid of ``nodes`` (nx, ny)
    vertices, in the surface frame [m]; ``solid``: closed by vertical walls and a flat bottom at
    ``base_z_m`` [m] (watertight, outward normals). Returns a ``trimesh.Trimesh``."""
    import trimesh  # see mesh_file: only when a mesh is made

    x0, x1, y0, y1 = surface.bounds_m
    X, Y = np.meshgrid(np.linspace(x0, x1, nodes[0]), np.linspace(y0, y1, nodes[1]))
    top = np.column_stack([X.ravel(), Y.ravel(), surface.height(X, Y).ravel()])
    idx = np.arange(X.size).reshape(X.shape)
    a, b = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel()
    c, d = idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    faces = np.concatenate([np.column_stack([a, b, c]), np.column_stack([a, c, d])])
    if not solid:
        return trimesh.Trimesh(top, faces, process=True)
    bottom = top.copy()
    bottom[:, 2] = base_z_m
    n = len(top)
    ring = np.concatenate([idx[0, :], idx[1:, -1], idx[-1, -2::-1], idx[-2:0:-1, 0]])
    nxt = np.roll(ring, -1)
    all_faces = [faces, faces[:, ::-1] + n, np.column_stack([ring, ring + n, nxt]),
                 np.column_stack([nxt, ring + n, nxt + n])]
    mesh = trimesh.Trimesh(np.vstack([top, bottom]), np.vstack(all_faces), process=True)
    mesh.fix_normals()
    return mesh
