"""F/T sensor compensation, the force filter, and the spinning pad's friction law."""

import numpy as np
import pytest
from scipy import signal

from surface_finish_env.force_sensing import (
    GRAVITY_MPS2,
    SecondOrderLowPass,
    compensated_normal_force,
)
from surface_finish_env.mjcf import ContactParameters
from surface_finish_env.tool_friction import tool_friction


def test_compensation_of_a_hanging_tool_reads_zero():
    # Tool axis pointing down: the flange holds the tool up with m g along -z_site.
    R = np.diag([1.0, -1.0, -1.0])
    sensor = R.T @ np.array([0.0, 0.0, 2.0 * GRAVITY_MPS2])  # flange force on the tool
    assert compensated_normal_force(sensor, R, 2.0) == pytest.approx(0.0, abs=1e-12)


def test_compensation_of_pressing_tool_reads_contact_force():
    R = np.diag([1.0, -1.0, -1.0])
    contact_world = np.array([0.0, 0.0, 10.0])  # the part pushes the tool up with 10 N
    flange_world = -contact_world + np.array([0.0, 0.0, 2.0 * GRAVITY_MPS2])
    assert compensated_normal_force(R.T @ flange_world, R, 2.0) == pytest.approx(10.0)


def test_filter_matches_scipy_butterworth():
    lowpass = SecondOrderLowPass(70.0, 1000.0)
    b, a = signal.butter(2, 70.0, fs=1000.0)
    np.testing.assert_allclose([lowpass.b0, lowpass.b1, lowpass.b2], b, rtol=1e-12)
    np.testing.assert_allclose([1.0, lowpass.a1, lowpass.a2], a, rtol=1e-12)
    x = np.random.default_rng(0).normal(size=200)
    lowpass.reset(0.0)
    np.testing.assert_allclose([lowpass(v) for v in x], signal.lfilter(b, a, x), atol=1e-12)


def test_filter_rejects_cutoff_above_nyquist():
    with pytest.raises(ValueError, match="Nyquist"):
        SecondOrderLowPass(70.0, 125.0)


def spinning_pad_friction_by_quadrature(v, normal_force, mu, omega, a, n=400):
    """Net Coulomb friction of a uniformly loaded spot of radius a spinning at omega and
    translating at v (2-D), integrated on a polar grid."""
    r = (np.arange(n) + 0.5) / n * a
    phi = (np.arange(n) + 0.5) / n * 2 * np.pi
    R, PHI = np.meshgrid(r, phi)
    x, y = R * np.cos(PHI), R * np.sin(PHI)
    sx, sy = v[0] - omega * y, v[1] + omega * x  # v + omega z × r
    norm = np.hypot(sx, sy)
    dA = R * (a / n) * (2 * np.pi / n)
    pressure = normal_force / (np.pi * a * a)
    return -mu * pressure * np.array([(sx / norm * dA).sum(), (sy / norm * dA).sum()])


@pytest.mark.parametrize("speed", [0.01, 0.05, 0.15])
def test_friction_law_matches_quadrature_for_a_spinning_pad(speed):
    contact = ContactParameters(friction_coefficient=0.3, spindle_speed_rad_s=157.0,
                                contact_spot_radius_m=0.01)
    v = np.array([speed, 0.0, 0.0])
    force, torque = tool_friction(v, 10.0, contact)
    exact = spinning_pad_friction_by_quadrature(v[:2], 10.0, 0.3, 157.0, 0.01)
    # first order in v / (omega a) = 0.1 at 0.15 m/s: the next term is O((v / omega a)^2)
    ratio = speed / (157.0 * 0.01)
    np.testing.assert_allclose(force[:2], exact, rtol=0.5 * ratio**2 + 0.01, atol=1e-9)
    assert force[2] == 0.0
    assert torque == pytest.approx(-2.0 / 3.0 * 0.3 * 10.0 * 0.01)


def test_friction_without_spindle_is_coulomb():
    contact = ContactParameters(spindle_speed_rad_s=0.0)
    force, torque = tool_friction(np.array([0.0, 0.2, 0.0]), 10.0, contact)
    np.testing.assert_allclose(force, [0.0, -0.3 * 10.0, 0.0])
    assert torque == 0.0
