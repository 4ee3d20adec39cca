"""Named presets of env options: the situations the controllers are evaluated in."""

from __future__ import annotations

from typing import Any

import numpy as np

from surface_finish_env.env import SurfaceFinishEnv

_PER_AXIS = 1.0 / np.sqrt(3.0)  # a per-axis range r / sqrt(3) bounds the total by r

SCENARIOS: dict[str, dict[str, Any]] = {
    # Start at rest on the first waypoint; the part is where the plan assumes.
    "nominal": {},
    # The part is shifted by up to 5 mm and rotated by up to 2 degrees (totals) from where the
    # plan assumes, drawn per episode.
    "registration": {
        "registration_translation_m": 0.005 * _PER_AXIS,
        "registration_rotation_rad": float(np.deg2rad(2.0)) * _PER_AXIS,
    },
    # The tool starts 10 mm off the surface and is lifted 10 mm off again at mid-path.
    "recontact": {
        "start_offset_m": 0.010,
        "lift_off_at_progress": 0.5,
        "lift_off_height_m": 0.010,
        "lift_off_duration_s": 0.2,
    },
    # Where the model is wrong and learning has room (residual RL): the registration error,
    # plus a pad stiffness drawn in 2500-6000 N/m (the controller is tuned for 4000), a force
    # sensor that reads 0.5-1.5 N high (a mis-set payload or a drifting offset: the reference
    # regulates the reading, so the true force is low by the bias), 10 ms of sensor lag and
    # 0.2 N of noise per sample.
    "randomized": {
        "registration_translation_m": 0.005 * _PER_AXIS,
        "registration_rotation_rad": float(np.deg2rad(2.0)) * _PER_AXIS,
        "pad_stiffness_range_N_per_m": (2500.0, 6000.0),
        "force_bias_N": (0.5, 1.5),
        "force_sensor_lag_s": 0.01,
        "force_noise_std_N": 0.2,
    },
    # Where a constant calibration is not enough: what the contact feels like varies per
    # episode and along the part. The tool starts 5 mm above the part, so the sensor can be
    # tared in free air (a real cell does; the reference policy's ``tare``) and a constant
    # bias is not the agent's to learn. Per episode: the registration error, a pad stiffness
    # of 2000-8000 N/m, 0-20 ms of sensor lag, a bias of 0.5-1.5 N, friction 0.2-0.5; along
    # the part, one to three softer regions (3 cm radius, 30-70 % of the stiffness at their
    # centre) at places drawn along the path.
    "variable": {
        "start_offset_m": 0.005,
        "registration_translation_m": 0.005 * _PER_AXIS,
        "registration_rotation_rad": float(np.deg2rad(2.0)) * _PER_AXIS,
        "pad_stiffness_range_N_per_m": (2000.0, 8000.0),
        "force_bias_N": (0.5, 1.5),
        "force_sensor_lag_s": (0.0, 0.02),
        "force_noise_std_N": 0.2,
        "friction_coefficient_range": (0.2, 0.5),
        "soft_region_count": (1, 3),
        "soft_region_radius_m": 0.03,
        "soft_region_stiffness_factor": (0.3, 0.7),
    },
}


def scenario_options(name: str) -> dict[str, Any]:
    """The env keyword arguments of scenario ``name``."""
    if name not in SCENARIOS:
        raise ValueError(f"unknown scenario {name!r}; valid scenarios: {sorted(SCENARIOS)}")
    return dict(SCENARIOS[name])


def make_scenario_env(name: str, **overrides: Any) -> SurfaceFinishEnv:
    """``SurfaceFinishEnv`` with the options of scenario ``name``, then ``overrides``."""
    return SurfaceFinishEnv(**{**scenario_options(name), **overrides})
