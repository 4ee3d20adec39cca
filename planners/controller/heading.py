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

The lag is carried unwrapped: the turn of t about n from one period to the next (the shorter
way, t turns little in a period) is added to it, so a reference that has fallen behind by more
than half a turn still catches up the way t turned, not the shorter way round. The reference's
angle about n then stays within the angles t has taken since the start, unwrapped, and so does
the wrist's: the programs place the last joint for that winding
(``planners.programs.raster.run_wrist_angles``). Taking the shorter way instead turns the wrist
a whole turn off it, the other way round (the cut-out sheet: docs/regions.md).
"""

from __future__ import annotations

from dataclasses import dataclass
from math import atan2, cos, isfinite, pi, sin, sqrt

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
        self._direction: np.ndarray | None = None  # the reference (unit)
        self._target: np.ndarray | None = None  # t made normal to the axis, last period (unit)
        self._lag = 0.0  # signed angle about the axis from the reference to t, unwrapped [rad]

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
        last = None if self._target is None else _in_plane(self._target, n)
        self._target = target
        if previous is None or last is None:
            self._direction, self._lag = target, 0.0
            return None
        # the lag, unwrapped: the angle from the reference to t (in (-π, π]) plus the whole
        # turns that put it nearest the last lag plus t's own turn since then
        angle = _signed_angle(previous, target, n)
        carried = self._lag + _signed_angle(last, target, n)
        lag = angle + 2.0 * pi * round((carried - angle) / (2.0 * pi))
        step = self.rate_max * dt
        if abs(lag) <= step:
            self._direction, self._lag = target, 0.0
            return None
        turn = step if lag > 0.0 else -step
        side = np.cross(n, previous)  # previous turned by +90° about n
        direction = cos(turn) * previous + sin(turn) * side
        self._direction, self._lag = direction, lag - turn
        rate = (self.rate_max if lag > 0.0 else -self.rate_max) * np.cross(n, direction)
        return GovernedHeading(direction, rate)


def _signed_angle(a: np.ndarray, b: np.ndarray, n: np.ndarray) -> float:
    """The angle [rad] in (-π, π] about the unit ``n`` from ``a`` to ``b`` (both normal to it)."""
    return atan2(float(n @ np.cross(a, b)), float(a @ b))


def _in_plane(v: np.ndarray, n: np.ndarray) -> np.ndarray | None:
    """``v`` without its component along the unit ``n``, normalized; None if (almost) along n."""
    p = v - float(v @ n) * n
    norm = sqrt(float(p @ p))
    if not norm > 1e-9 * sqrt(float(v @ v)):
        return None
    return p / norm
