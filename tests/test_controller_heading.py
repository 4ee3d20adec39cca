"""Heading governor: the reference direction of travel turns about the tool axis no faster
than its limit, stays normal to the axis, and hands over to t once it has caught up."""

import numpy as np
import pytest

from planners.controller.heading import HeadingGovernor

DT = 0.008  # [s], the 125 Hz control period


def _turning_tangent(rate: float, steps: int, axis: np.ndarray) -> np.ndarray:
    """Unit tangents in the plane normal to ``axis``, turning at ``rate`` [rad/s] about it."""
    e1 = np.cross(axis, [1.0, 0.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(axis, e1)
    a = rate * DT * np.arange(steps)
    return np.cos(a)[:, None] * e1 + np.sin(a)[:, None] * e2


@pytest.mark.parametrize("axis", [(0.0, 0.0, 1.0), (0.3, -0.2, 0.93)])
def test_slow_turns_pass_through_and_fast_turns_are_limited(axis):
    n = np.asarray(axis) / np.linalg.norm(axis)
    governor = HeadingGovernor(rate_max=2.0)
    for t in _turning_tangent(1.5, 50, n):  # below the limit: the paper's reference, t itself
        assert governor.update(3.0 * t, n, DT) is None
    governor.reset()
    targets = _turning_tangent(40.0, 30, n)  # a U-turn in 0.1 s
    out = [governor.update(t, n, DT) for t in targets]
    assert out[0] is None
    directions = np.array([o.direction_world for o in out[1:]])
    np.testing.assert_allclose(np.linalg.norm(directions, axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(directions @ n, 0.0, atol=1e-12)
    steps = np.arccos(np.clip(np.sum(directions[1:] * directions[:-1], axis=1), -1.0, 1.0))
    np.testing.assert_allclose(steps, 2.0 * DT, rtol=1e-9)  # exactly at the limit
    # the reported rate is the direction's own: its backward difference differs from the
    # derivative of a unit vector turning at ω by ω² dt / 2 (the chord's sag)
    rates = np.array([o.direction_rate_world for o in out[2:]])
    backward = np.diff(directions, axis=0) / DT
    np.testing.assert_allclose(backward, rates, atol=1.01 * 0.5 * 2.0**2 * DT)
    np.testing.assert_allclose(np.linalg.norm(rates, axis=1), 2.0, rtol=1e-12)


def test_the_reference_catches_up_and_hands_back_to_t():
    n = np.array([0.0, 0.0, 1.0])
    governor = HeadingGovernor(rate_max=2.0)
    assert governor.update(np.array([1.0, 0.0, 0.0]), n, DT) is None
    target = np.array([0.0, 1.0, 0.0])  # a 90° step of t
    limited = 0
    while governor.update(target, n, DT) is not None:
        limited += 1
        assert limited < 1000
    # pi/2 at 2 rad/s: 98 limited steps, then t itself again
    assert limited == int(np.floor((np.pi / 2) / (2.0 * DT)))


@pytest.mark.parametrize("rate", [0.0, -1.0, float("nan"), float("inf")])
def test_bad_rate_limit_is_named(rate):
    with pytest.raises(ValueError, match="rate_max"):
        HeadingGovernor(rate)
