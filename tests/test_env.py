"""SurfaceFinish-v1: API conformance, determinism, rewards, terminations, sensing."""

import os
import subprocess
import sys

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from env_harness import SimpleTracker
from gymnasium.utils.env_checker import check_env

import surface_finish_env  # noqa: F401  (registers the env)
from surface_finish_env.env import OBSERVATION_SIZE, REWARD_TERMS, SurfaceFinishEnv


@pytest.fixture(scope="module")
def env():
    environment = SurfaceFinishEnv()
    yield environment
    environment.close()


def test_gymnasium_checker_passes(env):
    check_env(env, skip_render_check=True)


def test_stable_baselines3_checker_passes():
    sb3_env_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    sb3_env_checker.check_env(SurfaceFinishEnv(), warn=True)


def test_make_with_module_prefix_in_a_fresh_interpreter():
    code = ("import gymnasium as gym; env = gym.make('surface_finish_env:SurfaceFinish-v1'); "
            "obs, _ = env.reset(seed=0); print(obs.shape)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == f"({OBSERVATION_SIZE},)"


def test_make_exposes_mujoco_env_structure():
    env = gym.make("SurfaceFinish-v1")
    u = env.unwrapped
    assert u.dt == pytest.approx(u.model.opt.timestep * u.frame_skip)
    assert u.dt == pytest.approx(1 / 125)
    assert u.data.qpos.shape == (7,)  # six arm joints and the pad slide
    env.close()


def run_episode(env, seed, steps, action_fn):
    obs, _ = env.reset(seed=seed)
    trace = [obs]
    for k in range(steps):
        obs, reward, terminated, truncated, info = env.step(action_fn(k, obs))
        trace.append(obs)
        if terminated or truncated:
            break
    return np.array(trace)


def test_same_seed_and_actions_give_identical_observations():
    kwargs = dict(registration_translation_m=0.003, registration_rotation_rad=0.01,
                  force_noise_std_N=0.2, force_bias_N=0.5, start_offset_m=0.002)
    rng = np.random.default_rng(7)
    actions = rng.uniform(-0.02, 0.02, size=(40, 6)).astype(np.float32)
    a = run_episode(SurfaceFinishEnv(**kwargs), 3, 40, lambda k, o: actions[k])
    b = run_episode(SurfaceFinishEnv(**kwargs), 3, 40, lambda k, o: actions[k])
    c = run_episode(SurfaceFinishEnv(**kwargs), 4, 40, lambda k, o: actions[k])
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


def test_registration_error_is_drawn_within_range(env):
    e = SurfaceFinishEnv(registration_translation_m=0.005, registration_rotation_rad=0.02)
    offsets = []
    for seed in range(5):
        e.reset(seed=seed)
        offsets.append(e.workpiece.p_world_workpiece - e.task.workpiece.p_world_workpiece)
        np.testing.assert_allclose(e.data.mocap_pos[0], e.workpiece.p_world_workpiece)
    offsets = np.array(offsets)
    assert np.all(np.abs(offsets) <= 0.005) and np.ptp(offsets, axis=0).min() > 0.0


def test_reward_terms_are_their_documented_definitions(env):
    """Each term from the signals the env reports, by the class docstring's formula
    (``-weight * min(x^2, 10)``, x the normalized error) with ``RewardConfig``'s defaults: the
    filtered true force against the target, the path error over its scale, the path speed
    against v_d, the tool-axis angle over its scale, the action's change; not the env's own
    arithmetic replayed."""
    from surface_finish_env.config import RewardConfig, SetupConfig

    cfg, f_d = RewardConfig(), SetupConfig().force_target_N
    v_d = env.task.path.speed_mps
    env.reset(seed=0)
    rng = np.random.default_rng(1)
    previous = np.zeros(6)
    for _ in range(30):
        action = rng.uniform(-0.05, 0.05, 6)
        _, reward, *_, info = env.step(action)
        x = {"force": (info["filtered_normal_force_N"] - f_d) / f_d,
             "path": info["path_error_m"] / cfg.path_error_scale_m,
             "speed": (info["speed_mps"] - v_d) / v_d,
             "alignment": info["tool_axis_error_rad"] / cfg.alignment_scale_rad,
             "smoothness": float(np.linalg.norm(action - previous))}
        weight = {"force": cfg.force_weight, "path": cfg.path_weight,
                  "speed": cfg.speed_weight, "alignment": cfg.alignment_weight,
                  "smoothness": cfg.smoothness_weight}
        for name, value in x.items():
            expected = -weight[name] * min(value * value, 10.0)
            assert info[f"reward_{name}"] == pytest.approx(expected, rel=1e-9, abs=1e-15), name
        assert info["reward_removal_uniformity"] == 0.0  # weight 0 by default
        previous = action


def test_reward_is_the_sum_of_its_terms(env):
    obs, _ = env.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(20):
        obs, reward, *_, info = env.step(rng.uniform(-0.01, 0.01, 6).astype(np.float32))
        terms = [info[f"reward_{name}"] for name in REWARD_TERMS]
        assert reward == sum(terms)
        assert all(t <= 0.0 for t in terms)
    for key in ("normal_force_N", "path_error_m", "speed_mps", "progress", "in_contact"):
        assert key in info


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_action_raises_before_reaching_mujoco(env, bad):
    env.reset(seed=0)
    qpos = env.data.qpos.copy()
    action = np.zeros(6, dtype=np.float32)
    action[2] = bad
    with pytest.raises(ValueError, match="finite"):
        env.step(action)
    np.testing.assert_array_equal(env.data.qpos, qpos)
    assert np.all(np.isfinite(env.data.ctrl))


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(robot="kuka"), r"valid robots: \['ur10', 'ur5'\]"),
        (dict(control_rate_hz=300.0), "whole multiple"),
        (dict(control_rate_hz=float("nan")), "control_rate_hz must be a positive finite"),
        (dict(physics_timestep_s=0.0), "physics_timestep_s must be a positive finite"),
        (dict(force_target_N=-1.0), "force_target_N"),
        (dict(force_target_N=60.0), r"force_target_N 60.0 N must be below max_force_N 50.0"),
        (dict(time_limit_s=0.0), "time_limit_s must be a positive finite"),
        (dict(time_limit_s=float("nan")), "time_limit_s must be a positive finite"),
        (dict(landing_debounce_s=-0.01), "landing_debounce_s must be a finite number >= 0"),
        (dict(render_mode="ascii"), r"valid: \[None, 'human', 'rgb_array'\]"),
        (dict(camera_name="ceiling"), r"unknown camera 'ceiling'; valid: \['overview'"),
        (dict(registration_rotation_rad=-0.1), "registration_rotation_rad"),
        (dict(task="circle"),
         r"valid tasks: \['planned', 'planned-waypoint-curve', 'waypoint-curve'\], a"),
        (dict(force_bias_N=(1.0, 0.5)), "force_bias_N"),
        (dict(pad_stiffness_range_N_per_m=(0.0, 10.0)), "pad_stiffness_range_N_per_m"),
        (dict(max_path_error_m=0.005), "completion_path_error_m 0.01 m must not exceed"),
        (dict(forse_target_N=10.0), r"unknown env option 'forse_target_N'; valid options"),
    ],
)
def test_invalid_options_are_named(kwargs, message):
    with pytest.raises(ValueError, match=message):
        SurfaceFinishEnv(**kwargs)


def test_step_before_reset_is_named():
    with pytest.raises(gym.error.ResetNeeded, match="reset"):
        SurfaceFinishEnv().step(np.zeros(6, dtype=np.float32))


def test_reset_rejects_unknown_options_and_applies_known_ones(env):
    with pytest.raises(ValueError, match=r"unknown reset options \['seed_offset'\]; valid: "
                                         r"registration_translation_m"):
        env.reset(seed=0, options={"seed_offset": 1})
    with pytest.raises(ValueError, match="registration_translation_m must be 3 finite"):
        env.reset(seed=0, options={"registration_translation_m": [0.0, np.nan, 0.0]})
    shift = np.array([0.001, -0.002, 0.0005])
    env.reset(seed=0, options={"registration_translation_m": shift, "force_bias_N": 0.7,
                               "pad_stiffness_N_per_m": 3000.0})
    np.testing.assert_allclose(env.workpiece.p_world_workpiece,
                               env.task.workpiece.p_world_workpiece + shift, atol=1e-15)
    assert env._force_bias == 0.7 and env.pad_stiffness_N_per_m == 3000.0
    env.reset(seed=0)  # options hold for one episode only
    np.testing.assert_array_equal(env.workpiece.p_world_workpiece,
                                  env.task.workpiece.p_world_workpiece)


def test_flying_off_the_path_is_not_success(env):
    """Projected progress alone called this run complete after 287 steps: the pad never
    touches the part and drifts 0.45 m off the path. It must end as 'left_path'."""
    env.reset(seed=0)
    action = np.array([0.1, -0.1, 0, 0, 0, 0], dtype=np.float32)
    for _ in range(2000):
        _, _, terminated, truncated, info = env.step(action)
        assert not info["is_success"]
        if terminated or truncated:
            break
    assert info["termination_reason"] == "left_path"
    assert info["path_error_m"] > env.termination.max_path_error_m
    assert info["finished_fraction"] < env.termination.completion_contact_fraction


def test_following_the_path_above_the_part_is_not_success():
    """The part 12 mm lower than planned and a tracker that does not press: the pad flies
    the whole path on the path but off the part, and the end is 'path_end_uncovered'."""
    env = SurfaceFinishEnv(max_off_contact_s=100.0)
    obs, _ = env.reset(seed=0, options={"registration_translation_m": [0.0, 0.0, -0.012]})
    tracker = SimpleTracker(env, force_target_N=0.0)
    for _ in range(int(env.time_limit_s / env.dt)):
        obs, _, terminated, truncated, info = env.step(tracker(obs))
        assert not info["in_contact"]
        if terminated or truncated:
            break
    assert info["termination_reason"] == "path_end_uncovered" and not info["is_success"]
    assert info["finished_fraction"] == 0.0


def test_held_tool_sensor_agrees_with_contact_force():
    """Press with 10 N and hold still: the gravity-compensated flange sensor along the tool
    axis and MuJoCo's contact force must agree within 2 % (static: no tool inertia)."""
    env = SurfaceFinishEnv()
    obs, _ = env.reset(seed=0)
    tracker = SimpleTracker(env, move=False)
    for _ in range(400):
        obs, _, terminated, truncated, info = env.step(tracker(obs))
        assert not (terminated or truncated)
    assert info["in_contact"]
    assert info["normal_force_N"] == pytest.approx(10.0, rel=0.02)
    assert info["measured_normal_force_N"] == pytest.approx(info["normal_force_N"], rel=0.02)


def test_following_the_path_completes_it():
    env = SurfaceFinishEnv()
    obs, _ = env.reset(seed=0)
    tracker = SimpleTracker(env)
    onsets = []
    for _ in range(int(env.time_limit_s / env.dt)):
        obs, _, terminated, truncated, info = env.step(tracker(obs))
        if "contact_onset_normal_velocity_mps" in info:
            onsets.append(info["contact_onset_normal_velocity_mps"])
        if terminated or truncated:
            break
    assert onsets == []  # it starts on the part and never leaves it: no landing
    assert info["termination_reason"] == "path_completed" and info["is_success"]
    assert info["finished_fraction"] >= env.termination.completion_contact_fraction
    assert terminated and not truncated
    assert info["progress"] == pytest.approx(1.0, abs=0.01)


def test_excessive_force_terminates():
    env = SurfaceFinishEnv(max_force_N=15.0)
    obs, _ = env.reset(seed=0)
    tracker = SimpleTracker(env, move=False, force_target_N=40.0)
    for _ in range(300):
        obs, _, terminated, _, info = env.step(tracker(obs))
        if terminated:
            break
    assert info["termination_reason"] == "excessive_force"
    assert info["normal_force_N"] > 15.0


def test_lost_contact_terminates():
    env = SurfaceFinishEnv(start_offset_m=0.02, max_off_contact_s=0.2)
    env.reset(seed=0)
    for k in range(100):  # noqa: B007 (k is the step count below)
        _, _, terminated, _, info = env.step(np.zeros(6, dtype=np.float32))
        if terminated:
            break
    assert info["termination_reason"] == "lost_contact"
    assert (k + 1) * env.dt == pytest.approx(0.2, abs=env.dt)


def test_joint_limit_terminates():
    env = SurfaceFinishEnv(start_offset_m=0.01, max_off_contact_s=100.0)
    env.reset(seed=0)
    action = np.zeros(6, dtype=np.float32)
    action[5] = 1.0  # spin the last wrist joint into its +2 pi limit
    for _ in range(400):
        _, _, terminated, _, info = env.step(action)
        if terminated:
            break
    assert info["termination_reason"] == "joint_limit"


def test_unstable_simulation_terminates(env, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo writes its warning to MUJOCO_LOG.TXT here
    env.reset(seed=0)
    env.data.qvel[1] = 1e12  # a blown-up state: MuJoCo warns and resets
    _, _, terminated, _, info = env.step(np.zeros(6, dtype=np.float32))
    assert terminated and info["termination_reason"] == "unstable_simulation"


def test_time_limit_truncates():
    env = SurfaceFinishEnv(time_limit_s=0.1)
    env.reset(seed=0)
    for k in range(100):  # noqa: B007 (k is the step count below)
        _, _, terminated, truncated, info = env.step(np.zeros(6, dtype=np.float32))
        if terminated or truncated:
            break
    assert truncated and not terminated and info["termination_reason"] == "time_limit"
    assert k + 1 == int(np.ceil(0.1 / env.dt))  # first step at or past the limit


def test_contact_onset_reports_normal_approach_velocity():
    """The landing velocity reported is the pad tip's velocity towards the part just before
    the touch: MuJoCo's own site velocity along the surface normal at the start of that
    control step, to 10 % (the tool's speed changes by ~2 % over the 8 ms before the touch;
    the step's mean velocity, which the contact stops mid-step, is a third of it)."""
    env = SurfaceFinishEnv(start_offset_m=0.003)
    obs, _ = env.reset(seed=0)
    tracker = SimpleTracker(env, move=False)
    velocity = np.zeros(6)
    onset = None
    for _ in range(300):
        mujoco.mj_objectVelocity(env.model, env.data, mujoco.mjtObj.mjOBJ_SITE,
                                 env._site_tip, velocity, 0)  # [ω; v], world frame
        v_tip_world = velocity[3:].copy()
        obs, _, terminated, _, info = env.step(tracker(obs))
        if "contact_onset_normal_velocity_mps" in info:
            onset = info["contact_onset_normal_velocity_mps"]
            break
    assert onset is not None
    expected = -float(v_tip_world @ env._surface.normal_world)  # towards the part: > 0
    assert expected > 0.01  # a real approach, a few cm/s under the force loop
    assert onset == pytest.approx(expected, rel=0.1)


@pytest.mark.skipif(os.environ.get("MUJOCO_GL") is None and not os.environ.get("DISPLAY"),
                    reason="no OpenGL backend: install libegl1 (CI does) or set MUJOCO_GL")
@pytest.mark.parametrize("camera", ["overview", "tool_camera"])
def test_rgb_array_render_shows_the_scene(camera):
    """Frames larger than the model's default 640 x 480 offscreen buffer (settled at
    construction), from either camera; the arm moving changes the picture."""
    env = SurfaceFinishEnv(render_mode="rgb_array", width=800, height=600, camera_name=camera)
    env.reset(seed=0)
    first = env.render()
    assert first.shape == (600, 800, 3) and first.dtype == np.uint8
    assert first.std() > 5.0  # not a blank image
    action = np.zeros(6, dtype=np.float32)
    action[0] = 0.5  # turn the base: the arm (and with it the tool camera) moves
    for _ in range(20):
        env.step(action)
    assert np.abs(env.render().astype(float) - first).mean() > 1.0
    env.close()


def test_path_state_uses_the_controllers_projection():
    """Eq. 20 has one implementation: the env's s̄_c is ``project_onto_path`` from the last s̄_c
    with the controllers' default window, and the path error is the pad tip's distance to
    P̄(s̄_c) on the spline (to rounding, 1e-12 m)."""
    from planners.controller.converging_path import project_onto_path
    from planners.controller.gains import ControllerGains
    from planners.controller.path_evaluator import PathEvaluator

    env = SurfaceFinishEnv()
    obs, info = env.reset(seed=0)
    path = env.task.path
    evaluator = PathEvaluator(path)
    window_s = ControllerGains().projection_window_m / path.speed_mps
    assert info["scaled_arc_length_s"] == project_onto_path(evaluator, info["pad_tip_world_m"])
    tracker = SimpleTracker(env)
    for _ in range(100):
        s_before = info["scaled_arc_length_s"]
        obs, _, terminated, truncated, info = env.step(tracker(obs))
        assert not (terminated or truncated)
        tip = info["pad_tip_world_m"]
        assert info["scaled_arc_length_s"] == project_onto_path(evaluator, tip, s_before,
                                                                window_s)
        assert info["path_error_m"] == pytest.approx(
            np.linalg.norm(tip - path.position(info["scaled_arc_length_s"])), abs=1e-12)
    assert info["scaled_arc_length_s"] > 0.5  # it travelled: the hint moved along the path


def test_one_gravity_for_physics_sensor_and_planner(env):
    """The MuJoCo model, the F/T compensation and the Pinocchio model (torques, planning) use one
    gravity: a mismatch would leave m Δg of tool weight in every force reading."""
    from surface_finish_env.force_sensing import GRAVITY_MPS2

    np.testing.assert_array_equal(env.unwrapped.model.opt.gravity, [0.0, 0.0, -GRAVITY_MPS2])
    np.testing.assert_array_equal(env.unwrapped.robot.model.gravity.linear,
                                  [0.0, 0.0, -GRAVITY_MPS2])


def test_the_old_version_is_refused_with_the_current_id():
    """v0's rules changed under its id (the class docstring's Version History): it is not
    registered, and gymnasium's error names v1."""
    import gymnasium as gym


    with pytest.raises(gym.error.Error, match="SurfaceFinish-v1"):
        gym.make("SurfaceFinish-v0")
    assert "## Version History" in surface_finish_env.SurfaceFinishEnv.__doc__


@pytest.mark.parametrize("old, new", [("spline", "waypoint-curve"),
                                      ("planned-waypoints", "planned-waypoint-curve")])
def test_a_v0_task_name_is_refused_with_its_v1_name(old, new):
    with pytest.raises(ValueError, match=f"named '{new}' since SurfaceFinish-v1"):
        SurfaceFinishEnv(task=old)
