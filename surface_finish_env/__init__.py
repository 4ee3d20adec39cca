"""surface_finish_env: robotic surface finishing in MuJoCo, as Gymnasium environments.

``import surface_finish_env`` registers ``SurfaceFinish-v1``; ``gymnasium.make(
"surface_finish_env:SurfaceFinish-v1")`` imports and registers it in one go.
"""

from gymnasium.envs.registration import register, registry

from surface_finish_env.env import SurfaceFinishEnv

__all__ = ["SurfaceFinishEnv"]

if "SurfaceFinish-v1" not in registry:
    register(id="SurfaceFinish-v1", entry_point="surface_finish_env.env:SurfaceFinishEnv")
