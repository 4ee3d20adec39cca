"""The flange F/T sensor as a robot controller sees it: gravity compensation and filtering."""

from __future__ import annotations

import numpy as np

GRAVITY_MPS2 = 9.81
"""|g| [m/s²] of the simulated world: ``mjcf.build_model`` sets the model's gravity to -z at this
magnitude, and the sensor compensation below uses the same (Pinocchio's default, which the
planner uses, is also 9.81; test_env.py checks all three agree)."""


def compensated_normal_force(
    sensor_force_site: np.ndarray, R_world_site: np.ndarray, tool_mass_kg: float
) -> float:
    """Contact force along the tool axis [N], positive when the tool presses on the part.

    The sensor at the flange reads the force the flange exerts on the tool, in the sensor
    frame (z = tool axis, towards the part). The tool's balance,
    f_flange + m g + f_contact = m a, gives with a ≈ 0 (static compensation, as on a real
    robot): f_contact = -f_flange - m g. Pressing means f_contact points along -z, so the
    normal force is f_flange_z + m (g_world . z_site) = f_z - m |g| R[2, 2].
    """
    return float(sensor_force_site[2] - tool_mass_kg * GRAVITY_MPS2 * R_world_site[2, 2])


class SecondOrderLowPass:
    """Second-order Butterworth low-pass (the paper filters the force at 70 Hz), one sample at a
    time, in direct form II transposed. Coefficients by the bilinear transform with prewarping.
    """

    def __init__(self, cutoff_hz: float, sample_rate_hz: float) -> None:
        if not 0.0 < cutoff_hz < 0.5 * sample_rate_hz:
            raise ValueError(
                f"cutoff {cutoff_hz} Hz must lie in (0, {0.5 * sample_rate_hz}) Hz (Nyquist)"
            )
        k = np.tan(np.pi * cutoff_hz / sample_rate_hz)
        norm = 1.0 / (1.0 + np.sqrt(2.0) * k + k * k)
        self.b0 = k * k * norm
        self.b1 = 2.0 * self.b0
        self.b2 = self.b0
        self.a1 = 2.0 * (k * k - 1.0) * norm
        self.a2 = (1.0 - np.sqrt(2.0) * k + k * k) * norm
        self.reset(0.0)

    def reset(self, value: float) -> None:
        """Start at steady state on ``value``."""
        self.z1 = value * (1.0 - self.b0)
        self.z2 = value * (self.b2 - self.a2)
        self.output = value

    def __call__(self, x: float) -> float:
        y = self.b0 * x + self.z1
        self.z1 = self.b1 * x - self.a1 * y + self.z2
        self.z2 = self.b2 * x - self.a2 * y
        self.output = y
        return y
