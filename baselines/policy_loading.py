"""Resolve a policy specification (``reference``, ``naive``, ``residual:DIR``) on a scenario."""

from __future__ import annotations

from typing import Any

from baselines.agent_files import PolicyLoadError, load_residual_policy
from baselines.evaluation import Policy
from baselines.policies import naive_policy, reference_policy
from surface_finish_env.config import SetupConfig
from surface_finish_env.env import SurfaceFinishEnv
from surface_finish_env.scenarios import make_scenario_env

CONTROLLER_POLICIES = {
    "reference": reference_policy,
    "paper-two-angle": lambda env: reference_policy(env, hold_tool_axis=False),
    "naive": naive_policy,
}
"""Model-based policies by name; ``paper-two-angle`` is the reference controller without the
tool-axis hold (eq. 30 alone)."""

POLICY_KINDS = (*CONTROLLER_POLICIES, "residual:DIR")
"""What ``--policy`` accepts."""


def load_policy(
    spec: str, scenario: str, robot: str | None = None, **env_kwargs: Any,
) -> tuple[SurfaceFinishEnv, Policy]:
    """The env of ``scenario`` and the policy ``spec`` on it. ``robot`` None: the saved
    agent's (``residual:DIR``) or the default robot; a robot that contradicts a saved agent's
    raises ``PolicyLoadError``. ``env_kwargs``: more env options (``render_mode``, ...)."""
    if spec.startswith("residual:"):
        env, policy = load_residual_policy(spec.split(":", 1)[1], scenario, robot=robot,
                                              **env_kwargs)
        return env, policy
    if spec not in CONTROLLER_POLICIES:
        raise PolicyLoadError(f"unknown policy {spec!r}; valid policies: {list(POLICY_KINDS)}")
    env = make_scenario_env(scenario, robot=robot or SetupConfig().robot, **env_kwargs)
    return env, CONTROLLER_POLICIES[spec](env)
