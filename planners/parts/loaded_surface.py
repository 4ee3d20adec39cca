"""What a part's source loads into: its surface model and where its surface frame sits."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from planners.parts.surface import HeightSurface


@dataclass(frozen=True, eq=False)
class LoadedSurface:
    """A part's finishing side ``surface`` (in its surface frame, z along the approach
    direction) and ``R_part_surface``, the surface frame in the part frame (same origin):
    ``p_part = R_part_surface @ p_surface`` [m]. ``source`` names the file or part, ``kind``
    its kind ("built-in", "height grid", "mesh", "scan"); ``diagnostics`` holds figures of the
    load (counts, spacings [m]) for reports."""

    surface: HeightSurface
    R_part_surface: np.ndarray
    source: str
    kind: str
    diagnostics: Mapping[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        R = np.asarray(self.R_part_surface, dtype=float)
        if R.shape != (3, 3) or not np.allclose(R.T @ R, np.eye(3), atol=1e-9) \
                or np.linalg.det(R) <= 0.0:
            raise ValueError(f"{self.source}: R_part_surface must be a rotation matrix")
        object.__setattr__(self, "R_part_surface", R)
