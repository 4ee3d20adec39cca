"""surface_finish_env: robotic surface finishing in MuJoCo, as Gymnasium environments.

``import surface_finish_env`` registers ``SurfaceFinish-v0``; ``gymnasium.make(
"surface_finish_env:SurfaceFinish-v0")`` imports and registers it in one go.
"""

from gymnasium.envs.registration import register, registry

from surface_finish_env.env import SurfaceFinishEnv

__all__ = ["SurfaceFinishEnv"]

if "SurfaceFinish-v0" not in registry:
    register(id="SurfaceFinish-v0", entry_point="surface_finish_env.env:SurfaceFinishEnv")
