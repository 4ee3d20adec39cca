"""Resolve a policy specification (``reference``, ``naive``, ``residual:DIR``) on a scenario."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from surface_finish_env.env import SurfaceFinishEnv
from surface_finish_env.scenarios import make_scenario_env

POLICY_KINDS = ("reference", "paper-two-angle", "naive", "residual:DIR")
"""``paper-two-angle``: the reference controller without the tool-axis hold (eq. 30 alone)."""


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
    makers = {"reference": reference_policy, "naive": naive_policy,
              "paper-two-angle": lambda env: reference_policy(env, hold_tool_axis=False)}
    if spec not in makers:
        raise PolicyLoadError(f"unknown policy {spec!r}; valid policies: {list(POLICY_KINDS)}")
    env = make_scenario_env(scenario, robot=robot, render_mode=render_mode)
    return env, makers[spec](env), None
