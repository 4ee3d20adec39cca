"""Heading governor: the reference direction of travel turns about the tool axis no faster
than its limit, stays normal to the axis, hands over to t once it has caught up, and catches up
the way t turned, also from more than half a turn behind (its angle stays within t's)."""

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


def _signed_steps(directions: np.ndarray, n: np.ndarray) -> np.ndarray:
    """The signed turn [rad] about ``n`` of each direction from the one before it."""
    a, b = directions[:-1], directions[1:]
    return np.arctan2(np.cross(a, b) @ n, np.sum(a * b, axis=1))


def _references(governor: HeadingGovernor, targets: np.ndarray, n: np.ndarray) -> np.ndarray:
    """The governor's reference at each target: t itself where it returns None."""
    out = [governor.update(t, n, DT) for t in targets]
    return np.array([t if o is None else o.direction_world
                     for t, o in zip(targets, out, strict=True)])


@pytest.mark.parametrize("sense", [1.0, -1.0])
@pytest.mark.parametrize("axis", [(0.0, 0.0, 1.0), (0.3, -0.2, 0.93)])
def test_a_reference_behind_by_more_than_half_a_turn_turns_the_way_t_turned(axis, sense):
    """t turns three quarters of a turn one way in a fraction of the time the reference needs,
    then holds: the reference falls behind by more than half a turn. It catches up by turning
    the same way the whole three quarters (the winding the programs place the wrist for,
    ``run_wrist_angles``), not a quarter turn the other way round (the shorter way to t's
    final direction)."""
    n = np.asarray(axis) / np.linalg.norm(axis)
    total = sense * 1.5 * np.pi
    turning = _turning_tangent(sense * 40.0, int(abs(total) / (40.0 * DT)) + 1, n)
    e1, e2 = turning[0], np.cross(n, turning[0])
    end = np.cos(total) * e1 + np.sin(total) * e2
    hold = np.repeat(end[None], int(abs(total) / (2.0 * DT)) + 10, axis=0)
    references = _references(HeadingGovernor(rate_max=2.0), np.vstack([turning, hold]), n)
    steps = _signed_steps(references, n)
    assert np.all(sense * steps >= -1e-12)  # never the other way round
    assert np.all(np.abs(steps) <= 2.0 * DT * (1.0 + 1e-9))  # at the limit at most
    np.testing.assert_allclose(steps.sum(), total, atol=1e-9)  # caught up, the whole way
    np.testing.assert_allclose(references[-1], end, atol=1e-9)


def test_the_reference_stays_within_the_angles_t_has_taken():
    """t turns back and forth about a tilted axis at rates up to five times the limit (a
    snake's U-turns faster than the wrist, then a join turning on): the reference's angle,
    unwrapped, stays within the range of t's unwrapped angles so far, so the wrist never winds
    beyond the path's own winding."""
    n = np.array([0.3, -0.2, 0.93]) / np.linalg.norm([0.3, -0.2, 0.93])
    rng = np.random.default_rng(7)
    rates = np.repeat(rng.uniform(-10.0, 10.0, 60), rng.integers(5, 60, 60))  # [rad/s]
    angle = np.concatenate([[0.0], np.cumsum(rates * DT)])  # t's, unwrapped
    e1 = np.cross(n, [1.0, 0.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    targets = np.cos(angle)[:, None] * e1 + np.sin(angle)[:, None] * e2
    references = _references(HeadingGovernor(rate_max=2.0), targets, n)
    reference = np.concatenate([[0.0], np.cumsum(_signed_steps(references, n))])
    assert np.ptp(angle) > 2.0 * np.pi  # t winds more than a turn, both ways
    assert np.all(reference >= np.minimum.accumulate(angle) - 1e-9)
    assert np.all(reference <= np.maximum.accumulate(angle) + 1e-9)
