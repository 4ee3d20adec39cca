"""The reference and naive policies: SB3's predict protocol, scenarios, and the targets."""

import numpy as np
import pytest

from baselines.evaluation import evaluate_episodes
from baselines.policies import naive_policy, reference_policy
from surface_finish_env.env import OBSERVATION_SIZE
from surface_finish_env.scenarios import SCENARIOS, make_scenario_env, scenario_options


def test_unknown_scenario_lists_valid_names():
    with pytest.raises(ValueError,
                       match=r"valid scenarios: \[.nominal., .randomized., .recontact."):
        scenario_options("windy")


def test_registration_scenario_stays_within_5_mm_and_2_degrees():
    env = make_scenario_env("registration")
    for seed in range(8):
        env.reset(seed=seed)
        shift = env.workpiece.p_world_workpiece - env.task.workpiece.p_world_workpiece
        R = env.workpiece.R_world_workpiece @ env.task.workpiece.R_world_workpiece.T
        angle = np.arccos(np.clip((np.trace(R) - 1) / 2, -1, 1))
        assert 0 < np.linalg.norm(shift) <= 0.005 + 1e-12
        assert 0 < angle <= np.deg2rad(2.0) + 1e-9


def test_recontact_scenario_starts_10_mm_off_the_surface():
    env = make_scenario_env("recontact")
    _, info = env.reset(seed=0)
    tip = info["pad_tip_world_m"]
    assert env.workpiece.closest_point(tip).signed_distance_m == pytest.approx(0.010, abs=2e-4)
    assert not info["in_contact"]


def test_predict_protocol_single_and_batched():
    env = make_scenario_env("nominal")
    policy = reference_policy(env)
    obs, _ = env.reset(seed=0)
    action, state = policy.predict(obs, state=None, episode_start=np.array([True]))
    assert action.shape == (6,) and action.dtype == np.float32 and state is None
    assert np.all(np.abs(action) <= 1.0)
    batch = np.stack([obs, obs])
    actions, _ = policy.predict(batch, episode_start=np.array([True, True]))
    assert actions.shape == (2, 6)
    np.testing.assert_allclose(actions[0], actions[1])
    # a restarted episode reproduces the first command exactly (integrators reset)
    again, _ = policy.predict(obs, episode_start=np.array([True]))
    np.testing.assert_array_equal(again, action)
    assert obs.shape == (OBSERVATION_SIZE,)


def test_sb3_evaluate_policy_scores_the_reference():
    evaluation = pytest.importorskip("stable_baselines3.common.evaluation")
    env = make_scenario_env("nominal")
    policy = reference_policy(env)
    mean_reward, _ = evaluation.evaluate_policy(policy, env, n_eval_episodes=1,
                                                deterministic=True, warn=False)
    assert np.isfinite(mean_reward) and mean_reward < 0.0


@pytest.fixture(scope="module")
def nominal_metrics():
    env = make_scenario_env("nominal")
    return evaluate_episodes(env, reference_policy(env), episodes=1, seed=0).metrics


def test_reference_meets_the_nominal_targets(nominal_metrics):
    m = nominal_metrics
    assert m["completion_rate"] == 1.0
    assert m["force_rmse_N"] <= 1.0
    assert abs(m["force_mean_N"] - 10.0) < 0.5
    assert m["path_rmse_m"] <= 0.5e-3
    assert m["speed_rmse_rel"] <= 0.01
    assert m["removal_uniformity_cov"] < 0.1  # 0.07 at v_d = 0.26 m/s (force drift ±0.5 N)


def test_reference_lands_softly_and_naive_does_not():
    env = make_scenario_env("recontact")
    ref = evaluate_episodes(env, reference_policy(env), episodes=1, seed=0).metrics
    naive = evaluate_episodes(env, naive_policy(env), episodes=1, seed=0).metrics
    assert ref["completion_rate"] == 1.0
    assert 0.0 < ref["impact_normal_velocity_mps"] <= 0.005
    assert naive["impact_normal_velocity_mps"] >= 3.0 * ref["impact_normal_velocity_mps"]
    assert ref["force_max_N"] <= 2.0 * 10.0


def test_every_scenario_builds():
    for name in SCENARIOS:
        make_scenario_env(name).reset(seed=0)


def test_tool_axis_hold_keeps_the_tool_on_the_normal(nominal_metrics):
    """Beyond the paper: eq. 30 alone steers only the direction of travel; on the twisted
    blade the tool then tilts off the normal by degrees, the hold keeps it within ~0.2°."""
    env = make_scenario_env("nominal")
    two_angle = evaluate_episodes(env, reference_policy(env, hold_tool_axis=False), episodes=1,
                                seed=0).metrics
    assert nominal_metrics["tool_axis_error_rad"] < 0.01
    assert two_angle["tool_axis_error_rad"] > 10.0 * nominal_metrics["tool_axis_error_rad"]
