"""The stable-baselines3 algorithms a residual agent can be trained with."""

from __future__ import annotations

ALGORITHMS = ("sac", "td3", "ppo")
"""Algorithm names, as the command line takes them."""


def algorithm_class(algo: str):
    """The SB3 class of ``algo`` (one of ``ALGORITHMS``); SB3 is imported here, not at module
    import, so that the command line starts without torch."""
    if algo not in ALGORITHMS:
        raise ValueError(f"unknown algo {algo!r}; valid algos: {list(ALGORITHMS)}")
    import stable_baselines3

    return getattr(stable_baselines3, algo.upper())
