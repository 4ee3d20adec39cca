"""Baselines: the paper's controller as a reference policy, evaluation, residual RL agents."""
