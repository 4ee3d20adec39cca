"""Triangle meshes from files (STL binary or ASCII, OBJ, PLY), read with trimesh and checked.

A mesh is either a closed solid or an open surface. ``solid=None`` decides by the mesh: no
boundary edge (watertight) makes a solid, else an open surface. A solid must be consistently
wound (trimesh's ``is_winding_consistent``) and is turned outward if its volume is negative;
a mesh with an edge shared by more than two faces is refused either way. An open surface
counts as two-sided. What the tool reaches of either is the side seen from the approach
direction (``visible_side``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from planners.parts.approach import approach_rotation
from planners.parts.errors import (
    EmptyWorkpieceFileError,
    NonFiniteDataError,
    NonManifoldMeshError,
    UnreadableWorkpieceFileError,
    UnsupportedFormatError,
)
from planners.parts.loaded_surface import LoadedSurface
from planners.parts.source_file import existing_file
from planners.parts.spline_surface import SplineSurface
from planners.parts.units import check_plausible_extent, unit_scale
from planners.parts.visible_side import MeshSampling, visible_side

MESH_SUFFIXES = (".stl", ".obj", ".ply")
"""File suffixes read as triangle meshes (a .ply without faces is a point cloud)."""


@dataclass(frozen=True, eq=False)
class MeshData:
    """A checked triangle mesh: ``vertices_m`` (V, 3) [m] in the part frame, ``faces`` (F, 3)
    vertex indices, ``solid`` whether it is a closed solid (outward wound), and the number of
    its ``boundary_edges`` (0 for a solid)."""

    vertices_m: np.ndarray
    faces: np.ndarray
    solid: bool
    boundary_edges: int


STL_HEADER_BYTES = 84
"""A binary STL's header: 80 free bytes, then the triangle count (uint32, little endian)."""

STL_TRIANGLE_BYTES = 50
"""A binary STL's record per triangle: normal, three vertices (float32) and a uint16."""


def read_geometry(path: str | Path):
    """What trimesh reads from ``path``: a ``trimesh.Trimesh`` (scenes concatenated) or a
    ``trimesh.PointCloud``; named errors for a missing, empty, truncated or unparsable file
    (``UnreadableWorkpieceFileError``) and for NaN or infinite vertices
    (``NonFiniteDataError``: checked before trimesh's processing, which would drop them)."""
    import trimesh  # ~1-4 s to import: only when a mesh is read

    path = existing_file(path)
    suffix = path.suffix.lower()
    if suffix not in MESH_SUFFIXES:
        raise UnsupportedFormatError(path, f"not a mesh file; mesh suffixes: {MESH_SUFFIXES}")
    if suffix == ".stl":
        check_stl_layout(path)
    loaded = _parse(path, suffix)
    if isinstance(loaded, trimesh.Scene):
        geometries = [g for g in loaded.dump() if isinstance(g, trimesh.Trimesh)
                      and len(g.faces) > 0]
        if not geometries:
            raise EmptyWorkpieceFileError(path, f"no triangle could be read from the "
                                                f"{suffix[1:].upper()} file")
        for geometry in geometries:
            check_finite_vertices(geometry.vertices, path)
        loaded = trimesh.util.concatenate([g.process() for g in geometries])
    if isinstance(loaded, trimesh.PointCloud):
        if len(loaded.vertices) == 0:
            raise EmptyWorkpieceFileError(path, "the file holds no vertex")
        return loaded
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise EmptyWorkpieceFileError(path, "the file holds no triangle")
    check_finite_vertices(loaded.vertices, path)
    return loaded.process()


def _parse(path: Path, suffix: str):
    """trimesh's unprocessed reading of ``path`` (vertices as in the file);
    ``UnreadableWorkpieceFileError`` naming the parser's complaint."""
    import trimesh

    try:
        return trimesh.load(str(path), file_type=suffix[1:], process=False)
    except Exception as error:  # trimesh's parsers raise anything on a malformed file
        raise UnreadableWorkpieceFileError(
            path, f"cannot parse as {suffix[1:].upper()}: the file is truncated or corrupt "
                  f"({type(error).__name__}: {error})") from error


def check_finite_vertices(vertices, path: str | Path) -> None:
    """``NonFiniteDataError`` naming ``path`` if any of ``vertices`` (V, 3) is NaN or
    infinite."""
    vertices = np.asarray(vertices, dtype=float)
    bad = ~np.isfinite(vertices).all(axis=1)
    if bad.any():
        raise NonFiniteDataError(path, f"{int(bad.sum())} of {len(vertices)} vertices are NaN "
                                       f"or infinite (the first is vertex "
                                       f"{int(np.flatnonzero(bad)[0])})")


def check_stl_layout(path: Path) -> None:
    """``UnreadableWorkpieceFileError`` if ``path`` is a binary STL whose length is not the
    one its header's triangle count gives, or an ASCII STL with no ``endsolid`` (a file cut
    short or corrupt); trimesh would read either as an empty mesh or fail on a reshape."""
    size = path.stat().st_size
    with open(path, "rb") as f:
        head = f.read(1024)
        if _is_ascii_stl(head):
            if b"endsolid" not in (head + f.read()).lower():
                raise UnreadableWorkpieceFileError(
                    path, "truncated or corrupt ASCII STL: no endsolid line ends its last "
                          "solid")
            return
    if size < STL_HEADER_BYTES:
        raise UnreadableWorkpieceFileError(
            path, f"truncated or corrupt binary STL: {size} bytes, shorter than the "
                  f"{STL_HEADER_BYTES}-byte header")
    count = int.from_bytes(head[STL_HEADER_BYTES - 4:STL_HEADER_BYTES], "little")
    expected = STL_HEADER_BYTES + STL_TRIANGLE_BYTES * count
    if size != expected:
        raise UnreadableWorkpieceFileError(
            path, f"truncated or corrupt binary STL: its header announces {count} triangles "
                  f"({expected} bytes) but the file has {size} bytes")


def _is_ascii_stl(head: bytes) -> bool:
    """Whether a file whose first bytes are ``head`` reads as an ASCII STL: it starts with
    ``solid`` and ``head`` is plain text (a binary STL's header may start with ``solid`` too,
    its records are not text)."""
    text = all(32 <= byte < 127 or byte in b"\t\n\r\f\v" for byte in head)
    return head.lstrip()[:5].lower() == b"solid" and text


def check_mesh(mesh, path: str | Path, scale: float, solid: bool | None = None) -> MeshData:
    """``MeshData`` of a ``trimesh.Trimesh`` scaled by ``scale`` [m per file unit] (module
    docstring for the checks); ``NonManifoldMeshError`` / ``NonFiniteDataError`` name
    ``path``."""
    vertices = np.asarray(mesh.vertices, dtype=float)
    if not np.all(np.isfinite(vertices)):
        bad = int((~np.isfinite(vertices)).any(axis=1).sum())
        raise NonFiniteDataError(path, f"{bad} of {len(vertices)} vertices are not finite")
    edges = np.asarray(mesh.edges_sorted, dtype=np.int64)
    _, counts = np.unique(edges[:, 0] * len(vertices) + edges[:, 1], return_counts=True)
    shared = int((counts > 2).sum())
    if shared:
        raise NonManifoldMeshError(path, f"{shared} edges are shared by more than two faces "
                                         "(a non-manifold mesh)")
    boundary = int((counts == 1).sum())
    closed = boundary == 0
    if solid is None:
        solid = closed
    if solid:
        if not closed:
            raise NonManifoldMeshError(path, f"a closed solid is needed but the mesh is not "
                                             f"watertight: {boundary} boundary edges")
        if not mesh.is_winding_consistent:
            raise NonManifoldMeshError(path, "a closed solid is needed but the faces are not "
                                             "consistently wound")
    faces = np.asarray(mesh.faces, dtype=np.int64)
    if solid and mesh.volume < 0.0:  # wound inward: turn the faces outward
        faces = faces[:, ::-1].copy()
    return MeshData(vertices * scale, faces, bool(solid), boundary)


def load_mesh_surface(path: str | Path, *, units: str = "m",
                      approach: tuple[float, float, float] = (0.0, 0.0, 1.0),
                      solid: bool | None = None,
                      sampling: MeshSampling = MeshSampling(),  # noqa: B008
                      geometry=None) -> LoadedSurface:
    """The side of a mesh file seen from ``approach`` (part frame) as a ``SplineSurface``
    through its ray-sampled heights (``visible_side``), in the surface frame
    ``approach_rotation(approach)``. ``geometry``: what ``read_geometry`` gave, when the
    caller has read the file already."""
    path = Path(path)
    scale = unit_scale(units, path)
    R_part_surface = approach_rotation(approach, path)
    geometry = read_geometry(path) if geometry is None else geometry
    if not hasattr(geometry, "faces"):
        raise EmptyWorkpieceFileError(path, "the file holds points but no triangle (read it "
                                            "as a scan)")
    mesh = check_mesh(geometry, path, scale, solid)
    check_plausible_extent(mesh.vertices_m, units, path)
    side = visible_side(mesh.vertices_m @ R_part_surface, mesh.faces, path, solid=mesh.solid,
                        boundary_edges=mesh.boundary_edges, sampling=sampling)
    surface = SplineSurface.from_samples(side.x_m, side.y_m, side.z_m, side.footprint,
                                         name=str(path))
    return LoadedSurface(surface, R_part_surface, str(path), "mesh",
                         {"faces": float(len(mesh.faces)), "solid": float(mesh.solid),
                          "rays": float(side.rays), "spacing_m": float(side.x_m[1] - side.x_m[0]),
                          "trimmed_nodes": float(side.trimmed_nodes)})
