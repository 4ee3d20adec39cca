"""The env on every kind of part source and every built-in part: ``gymnasium.make`` with
``workpiece=`` and ``placement=``, the reference controller completing the default path
(the weave along the part's long axis, planned on the fly) with force RMSE ≤ 1.0 N (the
project's target, as on the blade in test_policies.py)."""

import numpy as np
import pytest
from parts_sources import grid_mesh, noisy_scan

from baselines.evaluation import evaluate_episodes
from baselines.policies import reference_policy
from planners.parts import BUILTIN_PARTS, BladeGeometry, Workpiece

TRUTH = BladeGeometry()
PLACEMENT = (0.85, 0.0, 0.05)


def make_env(workpiece, placement=PLACEMENT, **kwargs):
    import gymnasium as gym

    import surface_finish_env  # noqa: F401

    return gym.make("SurfaceFinish-v1", workpiece=workpiece, placement=placement,
                    **kwargs).unwrapped


def run_reference(env) -> dict:
    result = evaluate_episodes(env, reference_policy(env), episodes=1, seed=0)
    return result.per_episode[0]


def assert_finishes(env) -> dict:
    metrics = run_reference(env)
    assert metrics["termination_reason"] == "path_completed", metrics
    assert metrics["force_rmse_N"] <= 1.0, metrics
    return metrics


@pytest.fixture(scope="module")
def sources(tmp_path_factory):
    root = tmp_path_factory.mktemp("env_parts")
    mesh = root / "blade_solid.stl"
    grid_mesh(TRUTH, (81, 201), solid=True, base_z_m=-0.08).export(mesh)
    scan = root / "blade_scan.xyz"
    np.savetxt(scan, noisy_scan(TRUTH, np.random.default_rng(0), hole=(0.03, 0.1, 0.014)))
    grid = root / "blade_grid.npz"
    x = np.linspace(-0.12, 0.12, 121)
    y = np.linspace(-0.3, 0.3, 301)
    X, Y = np.meshgrid(x, y)
    np.savez(grid, x=x, y=y, z=TRUTH.height(X, Y))
    return {"mesh": mesh, "scan": scan, "grid": grid}


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["mesh", "scan", "grid"])
def test_reference_finishes_a_loaded_part(sources, kind):
    """The part the env loaded is the file's: its ``workpiece`` answers closest-point queries
    on the true blade within the source's tolerance (0.05 mm, 0.3 mm for the scan), and the
    reference controller completes its path within 1 N RMS."""
    env = make_env(str(sources[kind]))
    truth = Workpiece.placed(TRUTH, PLACEMENT)
    foot, normal = truth.surface_point(0.02, -0.1)
    distance = env.task.workpiece.closest_point(foot + 0.004 * normal).signed_distance_m
    assert distance == pytest.approx(0.004, abs=3e-4 if kind == "scan" else 5e-5)
    assert_finishes(env)


@pytest.mark.slow
def test_loaded_mesh_part_renders(sources):
    """The rendered frame shows the loaded part: the workpiece geom's pixels (segmentation)
    cover a good part of the overview image."""
    import mujoco

    from surface_finish_env import mjcf

    env = make_env(str(sources["mesh"]), render_mode="rgb_array", width=160, height=120)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (120, 160, 3) and frame.dtype == np.uint8
    renderer = mujoco.Renderer(env.model, 120, 160)
    renderer.enable_segmentation_rendering()
    renderer.update_scene(env.data, camera="overview")
    segmentation = renderer.render()
    geom = env.model.geom(mjcf.WORKPIECE_GEOM).id
    assert (segmentation[..., 0] == geom).mean() > 0.01
    renderer.close()


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(BUILTIN_PARTS))
def test_reference_finishes_each_built_in_part(name):
    env = make_env(name, placement=None)
    assert env.task.workpiece.name == name
    assert_finishes(env)
