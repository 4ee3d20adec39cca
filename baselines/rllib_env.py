"""``SurfaceFinish-v1`` for RLlib: the env creator its workers call, and its registration.

Gymnasium's registry does not carry over to Ray's worker processes (``import
surface_finish_env`` registers ``SurfaceFinish-v1`` in the process that imports it only), so
RLlib needs a creator registered with ``ray.tune.registry.register_env``; ``make_env`` imports
``surface_finish_env`` itself, in whichever process it runs::

    from ray.rllib.algorithms.ppo import PPOConfig
    from baselines.rllib_env import ENV_NAME, register

    register()  # in the driver, before building the algorithm
    config = (PPOConfig().environment(ENV_NAME, env_config={"scenario": "randomized"})
              .env_runners(num_env_runners=2))
    algo = config.build_algo()
    print(algo.train()["env_runners"]["episode_return_mean"])

``env_config`` (RLlib passes it to ``make_env`` on every env runner): ``scenario`` (a name of
``surface_finish_env.scenarios.SCENARIOS``, default ``nominal``), ``residual`` (a dict of
``baselines.residual.ResidualSettings`` fields, or True for its defaults: the residual env on
the reference controller, as ``surface-finish train`` learns it, instead of the plain env),
and any env keyword (``robot``, ``workpiece``, ``time_limit_s``... as ``gym.make``
takes); an unknown keyword is the env's ``ValueError``. Ray is imported inside ``register``
only: importing this module needs no Ray. Needs ``ray[rllib]``, which pins its own gymnasium
(1.2.2 for Ray 2.60/2.61): install it in an environment of its own (docs/scale_out.md).
"""

from __future__ import annotations

from typing import Any

ENV_NAME = "SurfaceFinish-v1"
"""The name RLlib knows the env by (``register``); the same as gymnasium's id."""


def make_env(env_config: Any = None):
    """The env of ``env_config`` (module docstring): a ``SurfaceFinishEnv``, or a
    ``ResidualEnv`` on one with ``residual``. Imports the env package here, in the worker."""
    import surface_finish_env  # noqa: F401  (registers SurfaceFinish-v1 in this process)
    from surface_finish_env.scenarios import make_scenario_env

    options = dict(env_config or {})  # RLlib's EnvContext is a dict with worker attributes
    scenario = options.pop("scenario", "nominal")
    residual = options.pop("residual", None)
    if residual is not None and residual is not False:
        from baselines.residual import ResidualSettings, make_residual_env

        settings = ResidualSettings(**(residual if isinstance(residual, dict) else {}))
        return make_residual_env(scenario, settings, **options)
    return make_scenario_env(scenario, **options)


def register(name: str = ENV_NAME) -> str:
    """``ray.tune.registry.register_env(name, make_env)``; returns ``name``."""
    try:
        from ray.tune.registry import register_env
    except ImportError as exc:
        raise ImportError("RLlib needs ray[rllib] (in an environment of its own: it pins "
                          "gymnasium; see docs/scale_out.md)") from exc
    register_env(name, make_env)
    return name
