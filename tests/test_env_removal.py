"""The env's removal map: Preston's law accumulated per control step on the part, the step's
increment in info, and the optional uniformity reward term (weight 0 by default)."""

import gymnasium as gym
import numpy as np
import pytest

import surface_finish_env  # noqa: F401
from baselines.policies import reference_policy
from surface_finish_env.removal import (
    RemovalMap,
    accumulate_removal,
    region_depth_cov,
    removal_metrics,
)


def _episode(env):
    policy = reference_policy(env)
    obs, info = env.reset(seed=0)
    records = [info]
    first = np.ones(1, dtype=bool)
    while True:
        action, _ = policy.predict(obs, episode_start=first)
        first = np.zeros(1, dtype=bool)
        obs, reward, terminated, truncated, info = env.step(action)
        records.append(info)
        if terminated or truncated:
            return records


def test_removal_is_off_by_default_and_costs_no_reward():
    env = gym.make("SurfaceFinish-v1")
    records = _episode(env)
    assert env.unwrapped.removal_map is None
    assert all(r["reward_removal_uniformity"] == 0.0 for r in records[1:])
    assert "removed_volume_m3" not in records[-1]
    env.close()


def test_the_env_map_is_the_run_accumulated_offline_and_the_reward_telescopes():
    weight = 0.5
    env = gym.make("SurfaceFinish-v1", removal_uniformity_weight=weight)
    records = _episode(env)
    base = env.unwrapped
    removal = base.removal_map
    assert records[-1]["is_success"]
    # the per-step increments add up to the map's volume
    steps = records[1:]
    assert sum(r["removed_volume_m3"] for r in steps) == pytest.approx(
        removal.removed_volume_m3, rel=1e-12)
    assert removal.removed_volume_m3 > 0.0
    # the same run through accumulate_removal at once, from what info reports: the env feeds
    # it the pad tip before and after each step, the true normal force and the contact
    offline = RemovalMap.over(base.workpiece, base.removal_model,
                              base.config.reward.removal_margin_m)
    tips = np.array([r["pad_tip_world_m"] for r in records])
    accumulate_removal(offline, base.workpiece, tips,
                       np.array([r["normal_force_N"] for r in steps]),
                       np.array([r["in_contact"] for r in steps]), base.dt)
    np.testing.assert_allclose(removal.depth_m, offline.depth_m, rtol=1e-12,
                               atol=1e-12 * removal.depth_m.max())
    # the uniformity terms sum to -weight x the final CoV over the region
    cov = region_depth_cov(removal)
    assert cov == pytest.approx(removal_metrics(removal)["removal_depth_cov"], rel=1e-12)
    assert steps[-1]["removal_depth_cov"] == pytest.approx(cov, rel=1e-12)
    assert sum(r["reward_removal_uniformity"] for r in steps) == pytest.approx(-weight * cov,
                                                                                rel=1e-9)
    env.close()


@pytest.mark.parametrize(("kwargs", "message"), [
    (dict(removal_uniformity_weight=-1.0), "removal_uniformity_weight"),
    (dict(track_removal="yes"), "track_removal must be a bool"),
    (dict(removal_margin_m=-0.01), "removal_margin_m"),
])
def test_bad_removal_settings_are_named(kwargs, message):
    with pytest.raises(ValueError, match=message):
        gym.make("SurfaceFinish-v1", **kwargs)
