"""The third rotational DOF: roll error, feedforward rate and the ω replacement (tool_axis.py).

The feedforward is checked against a central difference (h = 1e-5 s, truncation ~h² |R'''|,
tolerance 1e-7 rad/s) of the desired frame R_d(s̄) built from scipy's splines.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from controller_harness import Surface, desired_rotation, weave_path

from planners.controller.path_evaluator import PathEvaluator
from planners.controller.tool_axis import (
    ToolAxisHold,
    ToolAxisReference,
    desired_roll_rate,
    replace_roll_rate,
    tool_axis_roll_error,
)


@pytest.fixture(scope="module")
def path():
    return weave_path(Surface())


def rot_y(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


@pytest.mark.parametrize("alpha", [-0.3, -0.01, 0.0, 0.02, 0.5])
def test_roll_error_undoes_a_rotation_about_tool_y(path, alpha):
    R_d = desired_rotation(path, 2.0)
    R_tool = R_d @ rot_y(alpha)  # tool rolled by α about its own Y axis
    phi = tool_axis_roll_error(R_tool, R_d[:, 2])
    assert phi == pytest.approx(-alpha, abs=1e-15)
    # rolling back by φ puts tool Z on the desired axis
    np.testing.assert_allclose((R_tool @ rot_y(phi))[:, 2], R_d[:, 2], atol=1e-15)


def test_roll_error_ignores_pitch(path):
    R_d = desired_rotation(path, 2.0)
    pitched = R_d @ pin.exp3(np.array([0.2, 0.0, 0.0]))  # about tool X: not a roll
    assert tool_axis_roll_error(pitched, R_d[:, 2]) == pytest.approx(0.0, abs=1e-15)


def test_feedforward_is_desired_frame_rate_about_tangent(path):
    ev = PathEvaluator(path)
    h = 1e-5
    rates = []
    for s in (0.8, 2.2, 3.6, 5.0):
        sample = ev.sample(s)
        axis = ev.tool_axis(s)
        ff = desired_roll_rate(sample.tangent_world, sample.tangent_derivative_world,
                               axis.axis_world, axis.axis_rate_world, 1.0)
        R = desired_rotation(path, s)
        dR = (desired_rotation(path, s + h) - desired_rotation(path, s - h)) / (2 * h)
        omega = pin.unSkew(dR @ R.T)  # world angular velocity of R_d at ds̄/dt = 1
        assert ff == pytest.approx(omega @ R[:, 1], abs=1e-7)
        rates.append(ff)
        assert desired_roll_rate(sample.tangent_world, sample.tangent_derivative_world,
                                 axis.axis_world, axis.axis_rate_world, 0.5) == pytest.approx(
            0.5 * ff)
    assert max(abs(r) for r in rates) > 0.02  # the test path does roll the normal


def test_replace_roll_rate():
    y = np.array([0.0, 0.6, 0.8])
    w = np.array([0.3, -0.2, 0.5])
    out = replace_roll_rate(w, y, 1.5)
    assert out @ y == pytest.approx(1.5)
    np.testing.assert_allclose(out - (out @ y) * y, w - (w @ y) * y, atol=1e-16)


def test_hold_pi_law():
    hold = ToolAxisHold(k_p=10.0, k_i=25.0, integral_limit=0.05)
    out = hold.update(ToolAxisReference(roll_error=0.01, roll_rate_feedforward=0.2), 0.008)
    assert out == pytest.approx(0.2 + 10.0 * 0.01 + 25.0 * 0.01 * 0.008)
    for _ in range(1000):
        hold.update(ToolAxisReference(1.0, 0.0), 0.008)
    assert hold.integral == 0.05
    hold.reset()
    assert hold.integral == 0.0
