"""The removal map: Preston's law over a spinning pad's spot, against closed forms."""

import math

import numpy as np
import pytest

from planners.parts import HeightSurface, Workpiece
from planners.parts.surface import rectangle_edge_distance
from surface_finish_env.removal import (
    RemovalMap,
    RemovalModel,
    accumulate_removal,
    cross_pass_cov,
    removal_metrics,
)


class TiltedPlate(HeightSurface):
    """z = slope · x over |x| ≤ 0.05, |y| ≤ 0.08 [m]."""

    def __init__(self, slope: float = 0.0) -> None:
        self.slope = slope
        self.bounds_m = (-0.05, 0.05, -0.08, 0.08)

    def derivatives(self, x, y):
        x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
        z = np.zeros_like(x)
        return self.slope * x, z + self.slope, z, z, z, z

    def derivatives_at(self, x, y):
        return self.slope * x, self.slope, 0.0, 0.0, 0.0, 0.0

    def edge_distance_m(self, x, y):
        return rectangle_edge_distance(x, y, 0.05, 0.08)


def _plate(slope: float = 0.0) -> Workpiece:
    # placed off the origin and turned: the map is in the part frame, whatever the placement
    return Workpiece.placed(TiltedPlate(slope), (0.8, 0.1, 0.05, 0.1, -0.2, 0.3), name="plate")


def _line(workpiece: Workpiece, x0: float, y_from: float, y_to: float, steps: int) -> np.ndarray:
    y = np.linspace(y_from, y_to, steps + 1)
    x = np.full_like(y, x0)
    return workpiece.surface_point(x, y)[0]


@pytest.mark.parametrize("pressure, factor", [("uniform", 2.0 / 3.0),
                                              ("hertz", 3.0 * math.pi / 16.0)])
def test_dwell_volume_is_the_closed_form(pressure, factor):
    """At rest, v_rel = ω × r: V = k_p T ∫ p ω r dA = factor · k_p F ω a T."""
    workpiece = _plate(slope=0.3)
    model = RemovalModel(pressure=pressure, resolution_m=2.5e-4)
    removal = RemovalMap.over(workpiece, model, margin_m=0.0)
    steps, dt, force = 50, 0.008, 10.0
    tips = np.repeat(workpiece.surface_point(0.01, -0.02)[0][None], steps + 1, axis=0)
    accumulate_removal(removal, workpiece, tips, np.full(steps, force), np.ones(steps, bool), dt)
    expected = (factor * model.preston_coefficient_m2_per_N * force * model.spindle_speed_rad_s
                * model.contact_spot_radius_m * steps * dt)
    # the grid's quadrature of ∫ p r dA (Σ p ΔA = F exactly): error ~ (res / a)^1.5 ≈ 0.4 %
    # (as a ratio: pytest.approx's default abs tolerance, 1e-12, dwarfs volumes of 1e-12 m³)
    assert removal.removed_volume_m3 / expected == pytest.approx(1.0, rel=6e-3, abs=0.0)


def test_sliding_volume_is_force_times_distance():
    """No spin: |v_rel| = v everywhere, V = k_p F v T = k_p F L, on a tilted plate too."""
    workpiece = _plate(slope=0.4)
    model = RemovalModel(spindle_speed_rad_s=0.0)
    removal = RemovalMap.over(workpiece, model, margin_m=0.0)
    steps, dt, force = 200, 0.008, 8.0
    tips = _line(workpiece, 0.0, -0.05, 0.05, steps)
    accumulate_removal(removal, workpiece, tips, np.full(steps, force), np.ones(steps, bool), dt)
    length = np.linalg.norm(tips[-1] - tips[0])
    expected = model.preston_coefficient_m2_per_N * force * length
    # exact but for the sub-sample centres' chord along the straight line (none here)
    assert removal.removed_volume_m3 / expected == pytest.approx(1.0, rel=1e-9, abs=0.0)


def test_sliding_depth_is_per_surface_area():
    """Uniform pressure F / (πa²) on the *surface* (not its plan projection, an ellipse on a
    tilted plate): a pass removes 2 k_p F / (π a) on its centre line (dwell 2a / v)."""
    workpiece = _plate(slope=0.4)
    model = RemovalModel(spindle_speed_rad_s=0.0, pressure="uniform", resolution_m=2.5e-4)
    removal = RemovalMap.over(workpiece, model, margin_m=0.0)
    steps = 200
    tips = _line(workpiece, 0.0, -0.05, 0.05, steps)
    accumulate_removal(removal, workpiece, tips, np.full(steps, 10.0), np.ones(steps, bool),
                       0.008)
    centre = removal.depth_m[np.abs(removal.y_m) < 0.02][:, np.argmin(np.abs(removal.x_m))]
    expected = 2.0 * model.preston_coefficient_m2_per_N * 10.0 / (
        np.pi * model.contact_spot_radius_m)
    # the cell nearest x = 0 is 0.125 mm off the line: chord 2√(a² − x²), 1e-4 short; the
    # spot's cells sum to F exactly; the chord's ends are cut at cell resolution (~1 %)
    np.testing.assert_allclose(centre / expected, 1.0, rtol=0.02)


def test_no_removal_out_of_contact():
    workpiece = _plate()
    model = RemovalModel()
    removal = RemovalMap.over(workpiece, model, margin_m=0.0)
    tips = _line(workpiece, 0.0, -0.05, 0.05, 10)
    accumulate_removal(removal, workpiece, tips, np.full(10, 10.0), np.zeros(10, bool), 0.01)
    assert removal.removed_volume_m3 == 0.0


@pytest.mark.parametrize("ratio, quoted", [(0.8, 0.13), (1.0, 0.15), (1.2, 0.32)])
def test_cross_pass_cov_uniform_pressure(ratio, quoted):
    """Parallel passes s apart, uniform pressure, ω a ≫ v: the map's CoV between the passes
    equals the 1D quadrature of the pass profile (an independent evaluation), which is the
    issue's closed-form figure to its two digits."""
    a = 0.01
    slow = RemovalModel(pressure="uniform", spindle_speed_rad_s=2000.0, resolution_m=5e-4,
                        contact_spot_radius_m=a, max_substep_m=5e-4)
    reference = cross_pass_cov(ratio * a, slow)
    assert reference == pytest.approx(quoted, abs=0.006)
    workpiece = _plate()
    removal = RemovalMap.over(workpiece, slow, margin_m=0.0)
    s = ratio * a
    for k in range(-4, 5):  # nine passes centred on x = 0, each y from -0.03 to 0.03
        steps = 120  # 0.5 mm per step
        tips = _line(workpiece, k * s, -0.03, 0.03, steps)
        # v = 0.5 mm / 0.01 s = 0.05 m/s, 1/400 of ω a: the feed's share of |v_rel| < 0.1 %
        accumulate_removal(removal, workpiece, tips, np.full(steps, 10.0),
                           np.ones(steps, bool), 0.01)
    x = removal.x_m
    band = np.abs(x) < 1.5 * s + 1e-12  # three periods in the middle, away from the last passes
    rows = np.abs(removal.y_m) < 0.015  # at least a from the pass ends
    profile = removal.depth_m[np.ix_(rows, band)].mean(axis=0)
    periods = np.abs(x[band]) < 1.5 * s
    cov = profile[periods].std() / profile[periods].mean()
    # measured: 5.8 % at s = 0.8 a (the ripple's minimum, the most sensitive to the grid's
    # 0.5 mm = a / 20 quadrature), 0.5 % at a, 1.4 % at 1.2 a
    assert cov == pytest.approx(reference, rel=0.07)


def test_cross_pass_cov_hertz_quoted_values():
    model = RemovalModel(pressure="hertz")
    values = [cross_pass_cov(r * model.contact_spot_radius_m, model) for r in (0.8, 1.0, 1.2)]
    np.testing.assert_allclose(values, [0.04, 0.21, 0.29], atol=0.006)


def test_metrics_of_a_uniform_map():
    workpiece = _plate()
    removal = RemovalMap.over(workpiece, RemovalModel(), margin_m=0.01)
    removal.depth_m[:] = 2e-6
    removal.depth_m[removal.y_m > 0.0, :] = 1e-6  # half the area at half depth
    m = removal_metrics(removal)
    assert m["removal_depth_mean_m"] == pytest.approx(1.5e-6, rel=0.02, abs=0.0)
    assert m["removal_depth_cov"] == pytest.approx(1.0 / 3.0, rel=0.03)
    assert m["coverage_fraction"] == 1.0  # 1 µm ≥ 50 % of 1.5 µm
    assert m["over_removed_area_m2"] == 0.0  # 2 µm < 150 % of 1.5
    # the region: inset by margin + a = 0.02 m: (0.1 - 0.04) x (0.16 - 0.04) m²
    assert m["region_area_m2"] == pytest.approx(0.06 * 0.12, rel=0.02)
