"""The reference and naive policies: SB3's predict protocol, scenarios, and the targets."""

import numpy as np
import pytest

from baselines.evaluation import evaluate_episodes
from baselines.policies import naive_policy, reference_policy
from planners.controller import ControllerGains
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


def test_sb3_evaluate_policy_scores_the_reference_like_our_loop():
    """SB3's evaluate_policy drives the policy through a VecEnv (batched observations,
    episode_start from its own bookkeeping): on the deterministic nominal scenario its return
    is exactly the return of our own loop."""
    from stable_baselines3.common import evaluation
    env = make_scenario_env("nominal")
    policy = reference_policy(env)
    mean_reward, _ = evaluation.evaluate_policy(policy, env, n_eval_episodes=1,
                                                deterministic=True, warn=False)
    obs, _ = env.reset(seed=0)
    total, start = 0.0, np.array([True])
    while True:
        action, _ = policy.predict(obs, episode_start=start)
        start = np.array([False])
        obs, reward, terminated, truncated, info = env.step(action)
        total += reward
        if terminated or truncated:
            break
    assert info["is_success"]
    # DummyVecEnv keeps rewards in float32: ~300 steps of rounding at 6e-8 each
    assert mean_reward == pytest.approx(total, rel=1e-6)


def test_a_plain_predict_loop_follows_the_path():
    """``predict(obs)`` without episode_start is not a start (sb3-contrib's recurrent
    protocol): the controller keeps its state, so a plain loop completes the path in the
    same steps as the protocol loop (it used to reset every call and crawl)."""
    env = make_scenario_env("nominal")
    counts = []
    for plain in (False, True):
        policy = reference_policy(env)
        obs, _ = env.reset(seed=0)
        for step in range(1, 5000):
            if plain:
                action, _ = policy.predict(obs)
            else:
                action, _ = policy.predict(obs, episode_start=np.array([step == 1]))
            obs, _, terminated, truncated, info = env.step(action)
            if terminated or truncated:
                break
        assert info["termination_reason"] == "path_completed"
        counts.append(step)
    assert counts[0] == counts[1]


def test_controller_policies_accept_a_wrapped_env():
    import gymnasium as gym

    env = gym.make("SurfaceFinish-v1")
    obs, _ = env.reset(seed=0)
    action, _ = reference_policy(env).predict(obs, episode_start=np.array([True]))
    assert action.shape == (6,) and np.all(np.abs(action) <= 1.0)
    with pytest.raises(TypeError, match="needs a SurfaceFinishEnv"):
        reference_policy(gym.make("Pendulum-v1"))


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


@pytest.mark.parametrize("scenario", ["nominal", "recontact"])
def test_the_tuned_loop_halves_the_papers_force_error_and_lands_as_softly(scenario):
    """The schedule lands on the paper's gains (the same touch-downs) and tracks on k_fp, k_fd
    scaled by (6, 8): a low-frequency force disturbance is rejected by the loop gain, so the
    steady error falls by up to those factors; half is a bound with margin for the
    disturbances above the loop's bandwidth that neither rejects."""
    env = make_scenario_env(scenario)
    paper = evaluate_episodes(env, reference_policy(env, ControllerGains.paper()), 1, 0).metrics
    tuned = evaluate_episodes(env, reference_policy(env), 1, 0).metrics
    assert tuned["completion_rate"] == paper["completion_rate"] == 1.0
    assert tuned["force_rmse_N"] <= 0.5 * paper["force_rmse_N"]
    assert tuned["impact_normal_velocity_mps"] <= paper["impact_normal_velocity_mps"] + 1e-4


def test_the_policies_take_the_loop_tuned_for_the_envs_robot():
    env = make_scenario_env("nominal", robot="ur5")
    for make in (reference_policy, naive_policy):
        controller = make(env)._make_controller()
        assert controller.gains == ControllerGains.tuned("ur5") != ControllerGains.tuned("ur10")


def test_every_scenario_sets_its_options():
    from dataclasses import fields

    for name, options in SCENARIOS.items():
        env = make_scenario_env(name)
        env.reset(seed=0)
        values = {f.name: getattr(getattr(env.config, group), f.name)
                  for group in ("setup", "sensing", "randomization", "reward", "termination")
                  for f in fields(getattr(env.config, group))}
        assert {k: values[k] for k in options} == options


def test_tool_axis_hold_keeps_the_tool_on_the_normal(nominal_metrics):
    """Beyond the paper: eq. 30 alone steers only the direction of travel; on the twisted
    blade the tool then tilts off the normal by degrees, the hold keeps it within ~0.2°."""
    env = make_scenario_env("nominal")
    two_angle = evaluate_episodes(env, reference_policy(env, hold_tool_axis=False), episodes=1,
                                seed=0).metrics
    assert nominal_metrics["tool_axis_error_rad"] < 0.01
    assert two_angle["tool_axis_error_rad"] > 10.0 * nominal_metrics["tool_axis_error_rad"]
