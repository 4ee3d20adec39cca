"""Land first, then travel (beyond the paper): the feed along the path waits for contact.

The paper's law always moves at v_d. A finishing program that starts (or is lifted) off the
part would then skip the stretch of path it covers in the air, and start removing material
before the force has built up. ``TravelGate`` scales the commanded speed by s ∈ [0, 1]:
s ramps up at 1 / ramp_s once the tool is in contact with at least ``force_fraction`` of the
target force, and ramps down at the same rate while it is off the part. The projection onto
the path is geometric, so the reference s̄_c simply waits.
"""

from __future__ import annotations


class TravelGate:
    def __init__(self, ramp_s: float, force_fraction: float, force_target_N: float) -> None:
        self.ramp_s = float(ramp_s)
        self.force_threshold_N = float(force_fraction) * float(force_target_N)
        self.scale = 0.0

    def reset(self, scale: float = 0.0) -> None:
        self.scale = float(scale)

    def update(self, normal_force_N: float, in_contact: bool, dt: float) -> float:
        """New speed scale in [0, 1] after a control period ``dt`` [s]."""
        if self.ramp_s <= 0.0:
            self.scale = 1.0
            return 1.0
        step = dt / self.ramp_s
        if in_contact and normal_force_N >= self.force_threshold_N:
            self.scale = min(1.0, self.scale + step)
        elif not in_contact:
            self.scale = max(0.0, self.scale - step)
        return self.scale
