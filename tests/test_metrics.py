"""Evaluation metrics on synthetic signals with known answers."""

import numpy as np
import pytest

from baselines.metrics import (
    EpisodeLog,
    average_metrics,
    episode_metrics,
    null_reasons,
    removal_profile,
)

DT = 0.008
V_D = 0.1
LENGTH = 0.4


def synthetic_log(force: np.ndarray, speed: np.ndarray | None = None) -> EpisodeLog:
    """A tool moving at ``speed`` over a 0.4 m path, always in contact."""
    n = len(force)
    speed = np.full(n, V_D) if speed is None else speed
    log = EpisodeLog(DT, V_D, LENGTH, 10.0)
    arc = np.cumsum(speed) * DT
    for k in range(n):
        log.record({
            "time_s": (k + 1) * DT, "normal_force_N": force[k],
            "filtered_normal_force_N": force[k], "in_contact": True,
            "path_error_m": 1e-4 * (k % 2), "speed_mps": speed[k],
            "progress": min(arc[k] / LENGTH, 1.0), "tool_axis_error_rad": 0.01,
            "finished_fraction": min(arc[k] / LENGTH, 1.0),
            "is_success": k == n - 1,
        })
    return log


def test_constant_force_and_speed_give_zero_errors_and_flat_removal():
    n = int(LENGTH / V_D / DT)
    m = episode_metrics(synthetic_log(np.full(n, 10.0)))
    assert m["completion_rate"] == 1.0
    assert m["force_rmse_N"] == pytest.approx(0.0, abs=1e-12)
    assert m["force_mean_N"] == pytest.approx(10.0)
    assert m["speed_rmse_rel"] == pytest.approx(0.0, abs=1e-12)
    assert m["tool_axis_error_rad"] == pytest.approx(0.01)
    # path error alternates 0 and 0.1 mm: RMS = 0.1 mm / sqrt(2)
    assert m["path_rmse_m"] == pytest.approx(1e-4 / np.sqrt(2), rel=0.02)
    assert m["path_max_m"] == pytest.approx(1e-4)
    # 0.8 mm per step in 1 mm bins, spread over a 20 mm spot: ripple of a few percent at most
    assert m["removal_uniformity_cov"] < 0.03


def test_sinusoidal_force_rmse_is_amplitude_over_sqrt2():
    n = int(LENGTH / V_D / DT)
    t = np.arange(n) * DT
    force = 10.0 + 2.0 * np.sin(2 * np.pi * 5.0 * t)  # 20 whole periods
    m = episode_metrics(synthetic_log(force), trim=0.0)
    assert m["force_rmse_N"] == pytest.approx(2.0 / np.sqrt(2.0), rel=1e-3)
    assert m["force_max_N"] == pytest.approx(12.0, abs=0.01)  # sampled at 125 Hz: 11.996


def test_speed_error_is_relative_to_v_d():
    n = int(LENGTH / (1.01 * V_D) / DT)
    m = episode_metrics(synthetic_log(np.full(n, 10.0), np.full(n, 1.01 * V_D)))
    assert m["speed_rmse_rel"] == pytest.approx(0.01, rel=1e-9)
    assert m["speed_mean_mps"] == pytest.approx(1.01 * V_D)


def test_removal_doubles_where_the_tool_dwells_twice_as_long():
    """Preston at constant force: removal ∝ dwell time, so half speed = twice the removal."""
    arc = np.concatenate([np.arange(0, 0.2, 0.001), np.arange(0.2, 0.4, 0.0005)])
    force = np.full(arc.size, 10.0)
    centres, removal = removal_profile(arc, force, np.ones(arc.size, bool), DT, 0.4)
    slow = removal[(centres > 0.25) & (centres < 0.35)].mean()
    fast = removal[(centres > 0.05) & (centres < 0.15)].mean()
    assert slow / fast == pytest.approx(2.0, rel=1e-6)
    # the removal density integrates to Σ F dt
    assert np.sum(removal) * 0.001 == pytest.approx(force.sum() * DT, rel=1e-9)


def test_off_contact_steps_are_excluded_and_impacts_reported():
    n = int(LENGTH / V_D / DT)
    log = synthetic_log(np.full(n, 10.0))
    log.in_contact[n // 2: n // 2 + 10] = [False] * 10
    log.normal_force_N[n // 2: n // 2 + 10] = [0.0] * 10
    log.filtered_normal_force_N[n // 2: n // 2 + 10] = [0.0] * 10
    log.onset_velocities_mps += [0.002, 0.004]
    m = episode_metrics(log)
    assert m["force_rmse_N"] == pytest.approx(0.0, abs=1e-12)
    assert m["impact_normal_velocity_mps"] == pytest.approx(0.004)
    assert m["contact_fraction"] == pytest.approx(1 - 10 / n)


def test_average_takes_means_and_worst_impact():
    a = {"force_rmse_N": 1.0, "impact_normal_velocity_mps": 0.001}
    b = {"force_rmse_N": 3.0, "impact_normal_velocity_mps": 0.004}
    avg = average_metrics([a, b])
    assert avg["force_rmse_N"] == 2.0
    assert avg["impact_normal_velocity_mps"] == 0.004
    assert avg["episodes"] == 2


def test_an_episode_without_contact_has_undefined_metrics_with_reasons():
    """No in-contact step: the tracking metrics have no value (NaN, written as JSON null),
    the mean over episodes stays undefined (it is not the mean of the others), and each
    undefined metric has a reason."""
    n = int(LENGTH / V_D / DT)
    flying = synthetic_log(np.zeros(n))
    flying.in_contact = [False] * n
    flying.completed = False
    m = episode_metrics(flying)
    assert np.isnan(m["force_rmse_N"]) and np.isnan(m["path_rmse_m"])
    assert m["contact_fraction"] == 0.0 and m["completion_rate"] == 0.0
    good = episode_metrics(synthetic_log(np.full(n, 10.0)))
    avg = average_metrics([good, m])
    assert np.isnan(avg["force_rmse_N"]) and avg["contact_fraction"] == pytest.approx(0.5)
    reasons = null_reasons(avg)
    assert set(reasons) >= {"force_rmse_N", "force_max_N", "path_rmse_m",
                            "removal_uniformity_cov"}
    assert "no in-contact step" in reasons["force_max_N"]
    assert "contact_fraction" not in reasons
