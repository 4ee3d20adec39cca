"""Approach (landing) law along the tool axis while out of contact (beyond the paper).

Out of contact eq. 33 alone would move the tool toward the surface at k_fp f_d (5 mm/s with the
default gains), whatever the distance. The controller knows the planned path, not the real
workpiece, so it estimates the distance to the surface along the tool Z axis from the reference:
d = (p_d - p_c)·z_tool (positive while the tool is above the planned surface), and commands

    v_f = min(v_max, v_land + k_a max(0, d - d_m)).

This is the normal component of the paper's converging path (DC decays like exp(β_s t), here
with k_a = -β_s by default), executed by translating along the tool axis instead of tilting the
direction of travel, so the tool lands with its axis on the normal. From the margin d_m above the
planned surface the speed is v_land (1.5 mm/s by default) and stays there below it: a workpiece
up to d_m higher or any amount lower than planned is met at v_land, one higher by δ > d_m at
v_land + k_a (δ - d_m). From 10 mm the defaults land in about 2 s; out of contact eq. 33 alone
would take 1 s but hit at k_fp f_d = 10 mm/s.
"""

from __future__ import annotations


def approach_speed(
    normal_distance_m: float,
    landing_speed_mps: float,
    approach_gain: float,
    approach_margin_m: float,
    approach_speed_max_mps: float,
) -> float:
    """v_f [m/s] (+ toward the surface) for the estimated distance d [m] along the tool axis."""
    d = normal_distance_m - approach_margin_m
    return min(approach_speed_max_mps, landing_speed_mps + approach_gain * (d if d > 0.0 else 0.0))
