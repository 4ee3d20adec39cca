"""Length units of part files, and the plausible size of a part.

Files are read in metres unless ``units="mm"``; a part whose largest extent falls outside
``PLAUSIBLE_EXTENT_M`` is almost surely read in the wrong unit, and is refused by name.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from planners.parts.errors import ImplausibleSizeError

UNIT_SCALE_M = {"m": 1.0, "mm": 1e-3}
"""Metres per file unit."""

PLAUSIBLE_EXTENT_M = (0.005, 5.0)
"""Smallest and largest extent [m] (the bounding box's longest side) of a part to finish."""


def unit_scale(units: str, source: str | Path = "units") -> float:
    """Metres per unit of ``units`` ("m" or "mm"); ``ValueError`` naming the valid units."""
    if units not in UNIT_SCALE_M:
        raise ValueError(f"{source}: unknown units {units!r}; valid units: {sorted(UNIT_SCALE_M)}")
    return UNIT_SCALE_M[units]


def check_plausible_extent(points_m: np.ndarray, units: str, source: str | Path) -> float:
    """The largest bounding-box side [m] of ``points_m`` (..., 3 or 2); ``ImplausibleSizeError``
    naming ``source`` if it lies outside ``PLAUSIBLE_EXTENT_M``."""
    pts = np.asarray(points_m, dtype=float)
    pts = pts.reshape(-1, pts.shape[-1])
    extent = float((pts.max(axis=0) - pts.min(axis=0)).max())
    low, high = PLAUSIBLE_EXTENT_M
    if extent > high:
        hint = " (looks like millimetres: pass units='mm')" if units == "m" else ""
        raise ImplausibleSizeError(source, f"the part is {extent:.3g} m across, larger than "
                                           f"{high:g} m{hint}")
    if extent < low:
        hint = " (looks like metres: pass units='m')" if units == "mm" else ""
        raise ImplausibleSizeError(source, f"the part is {extent:.3g} m across, smaller than "
                                           f"{low:g} m{hint}")
    return extent
