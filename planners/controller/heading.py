"""A rate-limited reference for the direction of travel (beyond the paper).

Eqs. 25-29 steer the tool Y axis onto the converging path's tangent t. Where t turns faster
than the wrist can turn the tool about its axis (a raster's U-turn, a corner, a dome's tight
weave at the blade's speed), the errors e_1, e_2 grow large and the law stops being the linear
one its gains were tuned for: θ turns about the world z axis, not the tool's, and on a tilted
surface a large θ error rotates the tool off the surface normal (on a raster's 6 mm U-turn on
the blade it tilted the tool and lost the contact: docs/paper.md §5.4).

``HeadingGovernor`` gives the orientation law a reference it can follow: the direction of t in
the plane normal to the tool axis n, turned toward t at no more than ``rate_max`` [rad/s] about
n. While t turns slower than that, the reference is t itself and the law is the paper's; while
it is limited, the heading lags and catches up on the next straight, the tool stays on the
surface normal, and the travel (``travel_twist``, which does not depend on the heading) keeps
the tool on the path. The pad is axisymmetric: its heading moves neither the pad nor the
contact.
"""

from __future__ import annotations

from dataclasses import dataclass
from math import atan2, cos, isfinite, sin, sqrt

import numpy as np


@dataclass(frozen=True, slots=True)
class GovernedHeading:
    """The limited reference direction (world, unit) and its time rate [1/s]."""

    direction_world: np.ndarray  # unit, normal to the axis it turns about
    direction_rate_world: np.ndarray  # d(direction)/dt [1/s]


class HeadingGovernor:
    """Rate limit on the reference direction of travel about the tool axis (module docstring).

    Args:
        rate_max: the largest turn rate of the reference about the tool axis [rad/s], > 0.
    """

    def __init__(self, rate_max: float) -> None:
        if not (isfinite(rate_max) and rate_max > 0.0):
            raise ValueError(f"rate_max must be a finite number > 0, got {rate_max}")
        self.rate_max = float(rate_max)
        self.reset()

    def reset(self) -> None:
        """Forget the reference: the next ``update`` starts on t."""
        self._direction: np.ndarray | None = None

    def update(
        self, tangent_world: np.ndarray, axis_world: np.ndarray, dt: float
    ) -> GovernedHeading | None:
        """The limited reference for this step, or ``None`` where t itself is followable.

        Args:
            tangent_world: the converging path's tangent t (any length, world).
            axis_world: the unit tool axis to turn about (the desired tool axis n_d, world).
            dt: the control period [s] since the last call.
        """
        n = np.asarray(axis_world, dtype=float)
        target = _in_plane(np.asarray(tangent_world, dtype=float), n)
        if target is None:  # t along the axis: nothing to turn toward
            return None
        previous = None if self._direction is None else _in_plane(self._direction, n)
        if previous is None:
            self._direction = target
            return None
        # signed angle about n from the reference to t
        angle = atan2(float(n @ np.cross(previous, target)), float(previous @ target))
        step = self.rate_max * dt
        if abs(angle) <= step:
            self._direction = target
            return None
        turn = step if angle > 0.0 else -step
        side = np.cross(n, previous)  # previous turned by +90° about n
        direction = cos(turn) * previous + sin(turn) * side
        self._direction = direction
        rate = (self.rate_max if angle > 0.0 else -self.rate_max) * np.cross(n, direction)
        return GovernedHeading(direction, rate)


def _in_plane(v: np.ndarray, n: np.ndarray) -> np.ndarray | None:
    """``v`` without its component along the unit ``n``, normalized; None if (almost) along n."""
    p = v - float(v @ n) * n
    norm = sqrt(float(p @ p))
    if not norm > 1e-9 * sqrt(float(v @ v)):
        return None
    return p / norm
