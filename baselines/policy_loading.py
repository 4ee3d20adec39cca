"""Resolve a policy specification (``reference``, ``naive``, ``residual:DIR``) on a scenario."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from surface_finish_env.env import SurfaceFinishEnv
from surface_finish_env.scenarios import make_scenario_env

POLICY_KINDS = ("reference", "naive", "residual:DIR")


class PolicyLoadError(ValueError):
    """The policy specification or its saved files are invalid."""


def load_policy(
    spec: str, scenario: str, robot: str = "ur10", render_mode: str | None = None,
) -> tuple[SurfaceFinishEnv, Any, Callable[[np.ndarray], np.ndarray] | None]:
    """The env of ``scenario`` and the policy ``spec`` on it (and an action hook, or None)."""
    from baselines.policies import naive_policy, reference_policy

    if spec.startswith("residual:"):
        from baselines.residual import load_residual_policy

        return load_residual_policy(spec.split(":", 1)[1], scenario, render_mode=render_mode)
    if spec not in ("reference", "naive"):
        raise PolicyLoadError(f"unknown policy {spec!r}; valid policies: {list(POLICY_KINDS)}")
    env = make_scenario_env(scenario, robot=robot, render_mode=render_mode)
    policy = reference_policy(env) if spec == "reference" else naive_policy(env)
    return env, policy, None
