"""The landing law along the tool axis while out of contact (beyond the paper).

Out of contact eq. 33 alone would move the tool toward the surface at k_fp f_d (40 mm/s with the
default gains and f_d = 10 N), whatever the distance, and hit at that speed. The controller knows
the planned path, not the real workpiece, so it estimates the distance to the surface along the
tool Z axis from the reference: d = (p_d - p_c)·z_tool (positive while the tool is above the
planned surface), and commands

    v_f = min(v_max, v_land + k_a max(0, d - d_m)).

Like the normal component of the paper's converging path (DC decays like exp(β_s t)), the height
above the margin decays exponentially, here at its own rate k_a (``landing_gain``), executed by
translating along the tool axis instead of tilting the direction of travel, so the tool lands
with its axis on the normal. From the margin d_m above the planned surface the speed is v_land
(``landing_speed_mps``) and stays there below it: a workpiece up to d_m higher or any amount
lower than planned is met at v_land, one higher by δ > d_m at v_land + k_a (δ - d_m).

With the defaults (v_max = 20 mm/s, k_a = 2.5 1/s, d_m = 1 mm, v_land = 3 mm/s) the tool lands
on the planned surface at 3 mm/s about 1.2 s after starting 10 mm above it
(``landing_time_s``); eq. 33 alone would hit at 40 mm/s, after 10 mm / (40 mm/s) = 0.25 s.
``tests/test_controller_force.py`` derives both from the defaults and checks them in closed loop.
"""

from __future__ import annotations

from math import log


def landing_normal_speed(
    normal_distance_m: float,
    landing_speed_mps: float,
    landing_gain: float,
    landing_margin_m: float,
    landing_speed_max_mps: float,
) -> float:
    """v_f [m/s] (+ toward the surface) for the estimated distance d [m] along the tool axis."""
    d = normal_distance_m - landing_margin_m
    return min(landing_speed_max_mps, landing_speed_mps + landing_gain * (d if d > 0.0 else 0.0))


def landing_time_s(
    height_m: float,
    landing_speed_mps: float,
    landing_gain: float,
    landing_margin_m: float,
    landing_speed_max_mps: float,
) -> float:
    """Time [s] for ``landing_normal_speed`` to bring the tool from ``height_m`` above the planned
    surface down to it, with the commanded speed applied exactly (no servo lag).

    Three phases: at v_max down to the height where v_land + k_a (d - d_m) = v_max, then
    d - d_m + v_land / k_a decays like exp(-k_a t) down to d = d_m, then d_m at v_land.
    """
    if not (landing_speed_mps > 0.0 and landing_gain > 0.0
            and landing_speed_max_mps >= landing_speed_mps):
        raise ValueError("needs v_land > 0, k_a > 0 and v_max >= v_land")
    d, t = float(height_m), 0.0
    d_cap = landing_margin_m + (landing_speed_max_mps - landing_speed_mps) / landing_gain
    if d > d_cap:
        t += (d - d_cap) / landing_speed_max_mps
        d = d_cap
    if d > landing_margin_m:
        offset = landing_speed_mps / landing_gain
        t += log((d - landing_margin_m + offset) / offset) / landing_gain
        d = landing_margin_m
    return t + max(d, 0.0) / landing_speed_mps
