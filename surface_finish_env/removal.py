"""The material-removal map of a finishing run: Preston's law over a spinning pad's contact spot.

Model (SI units; the map lives on a grid over the part's surface frame x, y):

- **Preston's law**: the depth removed per unit time at a point of the part under the pad is
  ż = k_p · p · |v_rel| [m/s], k_p the Preston coefficient [m²/N = 1/Pa], p the contact
  pressure [Pa], v_rel the sliding velocity of the pad over the part there [m/s].
- **Velocity field of a spinning pad**: v_rel(r) = v + ω × r, v the pad centre's velocity
  along the surface (its component on the tangent plane), ω = ω_s z_tool the spindle's rate
  about the tool axis (z_tool = −normal, into the part), r the point's offset from the spot's
  centre. With ω_s a ≫ |v| (1500 rpm, a = 1 cm: ω_s a = 1.57 m/s, the feed ~0.2 m/s) the removal is
  set by ω_s r and nearly independent of the feed.
- **Pressure over the spot** (radius a, the pad's contact spot): ``"hertz"`` (default), the
  sphere-on-surface distribution p(r) = p₀ √(1 − r²/a²), p₀ = 3F / (2πa²); or ``"uniform"``,
  p = F / (πa²). F is the simulated normal force of the step. On the grid the pressure is
  normalized so that Σ p ΔA = F exactly in every step (no discretization loss of force).
- **Accumulation**: per control step, over sub-samples of the segment the pad centre swept in
  it (at most ``max_substep_m`` apart, so no stripes between steps), every grid cell within
  distance a (measured in 3D on the surface) of the sub-sample's centre gains
  k_p p |v_rel| Δt / n_sub. Depth is along the normal; volume = Σ depth · ΔA with ΔA the
  surface area of a cell (plan area × √(1 + |∇h|²)).

Closed forms the tests check (``tests/test_removal.py``): a pad dwelling at v = 0 removes
V = k_p T ∫ p ω r dA = (2/3) k_p F ω a T (uniform) or (3π/16) k_p F ω a T (Hertz); a
non-spinning pad sliding at v removes V = k_p F v T; parallel passes s apart give the
cross-pass CoV of ``cross_pass_cov`` (1D quadrature of the pass profile).

Metrics (``removal_metrics``) over the **finished region**: the footprint inset by the
program's margin plus the spot radius a: where every pass near a point sweeps it with the
whole spot (within a of the outermost pass line or of a pass end the removal tapers off, by
construction of any raster). Mean depth (area-weighted), CoV (area-weighted std / mean),
covered fraction (area with depth ≥ 50 % of the mean), over- and under-removed area [m²]
(depth > 150 % / < 50 % of the mean). The same over the footprint inset by the margin only is
reported too (``*_margin_only``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from planners.parts.workpiece import Workpiece
from planners.robot import DEFAULT_CONTACT_SPOT_RADIUS_M
from surface_finish_env.mjcf import ContactParameters

PRESSURE_DISTRIBUTIONS = ("hertz", "uniform")
DEFAULT_PRESTON_COEFFICIENT = 1e-12
"""k_p [m²/N]: order of abrasive polishing of metals (1e-13 … 1e-11 in the literature); the map's
shape does not depend on it, only its scale."""
DEFAULT_SPINDLE_SPEED_RAD_S = ContactParameters().spindle_speed_rad_s
"""ω_s [rad/s]: the env's ``ContactParameters.spindle_speed_rad_s`` (1500 rpm)."""


@dataclass(frozen=True)
class RemovalModel:
    """Preston's law with a spinning pad (module docstring). SI units."""

    preston_coefficient_m2_per_N: float = DEFAULT_PRESTON_COEFFICIENT
    contact_spot_radius_m: float = DEFAULT_CONTACT_SPOT_RADIUS_M
    spindle_speed_rad_s: float = DEFAULT_SPINDLE_SPEED_RAD_S
    pressure: str = "hertz"  # PRESSURE_DISTRIBUTIONS
    resolution_m: float = 1e-3  # grid spacing over the part's surface frame, ≤ 1 mm
    max_substep_m: float = 2.5e-4  # sub-sample spacing along a control step's sweep

    def __post_init__(self) -> None:
        for name in ("preston_coefficient_m2_per_N", "contact_spot_radius_m", "resolution_m",
                     "max_substep_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"RemovalModel.{name} must be > 0, got {value}")
        if not (math.isfinite(self.spindle_speed_rad_s) and self.spindle_speed_rad_s >= 0.0):
            raise ValueError(f"RemovalModel.spindle_speed_rad_s must be >= 0, got "
                             f"{self.spindle_speed_rad_s}")
        if self.resolution_m > 1e-3:
            raise ValueError(f"RemovalModel.resolution_m must be <= 1 mm, got "
                             f"{self.resolution_m}")
        if self.pressure not in PRESSURE_DISTRIBUTIONS:
            raise ValueError(f"RemovalModel.pressure must be one of {PRESSURE_DISTRIBUTIONS}, "
                             f"got {self.pressure!r}")

    def pressure_shape(self, r_m: np.ndarray) -> np.ndarray:
        """p(r) / p₀ over the spot (0 outside it)."""
        rho2 = np.square(np.asarray(r_m, dtype=float) / self.contact_spot_radius_m)
        inside = rho2 <= 1.0
        if self.pressure == "uniform":
            return inside.astype(float)
        return np.sqrt(np.clip(1.0 - rho2, 0.0, None)) * inside


@dataclass
class RemovalMap:
    """Removed depth on a grid over the part's surface frame (rows along y, columns along x)."""

    x_m: np.ndarray  # (nx,) cell centres, surface frame [m]
    y_m: np.ndarray  # (ny,)
    depth_m: np.ndarray  # (ny, nx) removed depth along the normal [m]
    region_mask: np.ndarray  # (ny, nx) bool: the finished region (module docstring)
    margin_mask: np.ndarray  # (ny, nx) bool: the footprint inset by the margin only
    cell_area_m2: np.ndarray  # (ny, nx) surface area of each cell [m²]
    model: RemovalModel

    @classmethod
    def over(cls, workpiece: Workpiece, model: RemovalModel, margin_m: float) -> RemovalMap:
        """An empty map over ``workpiece``'s footprint."""
        x0, x1, y0, y1 = workpiece.surface.bounds_m
        res = model.resolution_m
        x = np.arange(x0 + 0.5 * res, x1, res)
        y = np.arange(y0 + 0.5 * res, y1, res)
        X, Y = np.meshgrid(x, y)
        _, h_x, h_y = workpiece.surface.derivatives(X, Y)[:3]
        area = res * res * np.sqrt(1.0 + h_x * h_x + h_y * h_y)
        surface = workpiece.surface
        return cls(x, y, np.zeros(X.shape), surface.inside(X, Y, margin_m
                                                           + model.contact_spot_radius_m),
                   surface.inside(X, Y, margin_m), area, model)

    @property
    def removed_volume_m3(self) -> float:
        return float(np.sum(self.depth_m * self.cell_area_m2))


def accumulate_removal(removal: RemovalMap, workpiece: Workpiece, pad_tip_world_m: np.ndarray,
                       normal_force_N: np.ndarray, in_contact: np.ndarray, dt_s: float,
                       progress: bool = False) -> RemovalMap:
    """Add the removal of a run to ``removal`` (in place; returned).

    ``pad_tip_world_m`` (T+1, 3): the pad's contact point at the start and after each of the T
    control steps (world frame); ``normal_force_N`` (T,) and ``in_contact`` (T,) of each step;
    ``dt_s`` the control period. The pad centre's velocity in step i is
    (p_{i+1} − p_i) / dt, projected on the tangent plane.
    """
    model = removal.model
    tips = np.asarray(pad_tip_world_m, dtype=float)
    force = np.asarray(normal_force_N, dtype=float)
    contact = np.asarray(in_contact, dtype=bool)
    if tips.ndim != 2 or tips.shape[1] != 3 or tips.shape[0] != force.size + 1 \
            or contact.shape != force.shape:
        raise ValueError(f"pad_tip_world_m must be (T+1, 3) with normal_force_N and in_contact "
                         f"(T,), got {tips.shape}, {force.shape}, {contact.shape}")
    local = workpiece.to_local(tips)
    surface = workpiece.surface
    a, res = model.contact_spot_radius_m, model.resolution_m
    x, y = removal.x_m, removal.y_m
    reach = int(math.ceil(a / res)) + 1
    kp, w = model.preston_coefficient_m2_per_N, model.spindle_speed_rad_s
    steps = np.flatnonzero(contact & (force > 0.0))
    if progress:
        from tqdm.auto import tqdm

        steps = tqdm(steps, desc="removal", leave=False)
    for i in steps:
        p0, p1 = local[i, :2], local[i + 1, :2]
        sweep = float(np.linalg.norm(p1 - p0))
        n_sub = max(1, int(math.ceil(sweep / model.max_substep_m)))
        frac = (np.arange(n_sub) + 0.5) / n_sub
        centres = p0[None, :] + frac[:, None] * (p1 - p0)[None, :]  # (S, 2) plan
        lo = np.searchsorted(x, centres[:, 0].min() - a) - 1
        hi = np.searchsorted(x, centres[:, 0].max() + a) + 1
        jlo = np.searchsorted(y, centres[:, 1].min() - a) - 1
        jhi = np.searchsorted(y, centres[:, 1].max() + a) + 1
        ix = slice(max(lo, 0), min(hi, x.size))
        iy = slice(max(jlo, 0), min(jhi, y.size))
        if ix.start >= ix.stop or iy.start >= iy.stop or reach <= 0:
            continue
        X, Y = np.meshgrid(x[ix], y[iy])
        Z = surface.height(X, Y)
        cells = np.stack([X, Y, Z], axis=-1)  # (ny', nx', 3) surface frame
        c_h = surface.height(centres[:, 0], centres[:, 1])
        c3 = np.column_stack([centres, c_h])  # (S, 3) spot centres on the surface
        normal = surface.normal(centres[:, 0], centres[:, 1])  # (S, 3) outward
        v = (local[i + 1] - local[i]) / dt_s
        r_vec = cells[None] - c3[:, None, None, :]  # (S, ny', nx', 3)
        r = np.linalg.norm(r_vec, axis=-1)
        shape = model.pressure_shape(r)
        area = removal.cell_area_m2[iy, ix]
        total = np.sum(shape * area[None], axis=(1, 2))  # Σ p/p0 ΔA per sub-sample
        ok = total > 0.0
        if not ok.any():
            continue
        p = shape * (force[i] / np.where(ok, total, 1.0))[:, None, None]  # [Pa], Σ p ΔA = F
        v_t = v[None, :] - np.sum(v[None, :] * normal, axis=1)[:, None] * normal  # (S, 3)
        spin = -w * normal  # ω = ω_s z_tool, z_tool = −normal
        v_rel = v_t[:, None, None, :] + np.cross(spin[:, None, None, :], r_vec)
        rate = kp * p * np.linalg.norm(v_rel, axis=-1)
        removal.depth_m[iy, ix] += np.sum(rate[ok], axis=0) * (dt_s / n_sub)
    return removal


def region_depth_cov(removal: RemovalMap) -> float:
    """Area-weighted CoV of the removed depth over the finished region (0 before any removal;
    the env's uniformity reward term)."""
    depth = removal.depth_m[removal.region_mask]
    area = removal.cell_area_m2[removal.region_mask]
    mean, cov = _weighted_mean_cov(depth, area)
    return cov if mean > 0.0 else 0.0


def _weighted_mean_cov(depth: np.ndarray, area: np.ndarray) -> tuple[float, float]:
    """Area-weighted mean [m] and CoV (inf at mean 0) of ``depth`` over cells of ``area``."""
    mean = float(np.sum(depth * area) / area.sum())
    std = float(np.sqrt(np.sum(area * (depth - mean) ** 2) / area.sum()))
    return mean, (std / mean if mean > 0 else float("inf"))


def removal_metrics(removal: RemovalMap) -> dict[str, float]:
    """Mean depth [m], CoV, covered fraction, over-/under-removed area [m²] over the finished
    region, and the same over the margin-only region (module docstring)."""
    out: dict[str, float] = {"removed_volume_m3": removal.removed_volume_m3}
    for suffix, mask in (("", removal.region_mask), ("_margin_only", removal.margin_mask)):
        depth, area = removal.depth_m[mask], removal.cell_area_m2[mask]
        if depth.size == 0 or area.sum() <= 0.0:
            stats = dict.fromkeys(("mean", "cov", "covered", "over", "under"), float("nan"))
        else:
            mean, cov = _weighted_mean_cov(depth, area)
            stats = {
                "mean": mean,
                "cov": cov,
                "covered": float(area[depth >= 0.5 * mean].sum() / area.sum()),
                "over": float(area[depth > 1.5 * mean].sum()),
                "under": float(area[depth < 0.5 * mean].sum()),
            }
        out[f"removal_depth_mean_m{suffix}"] = stats["mean"]
        out[f"removal_depth_cov{suffix}"] = stats["cov"]
        out[f"coverage_fraction{suffix}"] = stats["covered"]
        out[f"over_removed_area_m2{suffix}"] = stats["over"]
        out[f"under_removed_area_m2{suffix}"] = stats["under"]
        out[f"region_area_m2{suffix}"] = float(area.sum())
    return out


def pass_profile(offset_m: np.ndarray, model: RemovalModel, samples: int = 2001) -> np.ndarray:
    """Depth across one straight pass at lateral ``offset_m`` from its line, per k_p F / v, in
    the limit ω a ≫ v (|v_rel| = ω r): ∫ p(r)/F · ω r dx along the chord at that offset
    [1/m]. Independent of the grid: 1D quadrature (trapezoid) of the closed-form pressure."""
    a = model.contact_spot_radius_m
    y = np.atleast_1d(np.asarray(offset_m, dtype=float))
    half = np.sqrt(np.clip(a * a - y * y, 0.0, None))
    t = np.linspace(-1.0, 1.0, samples)[:, None]
    xs = t * half[None, :]
    r = np.sqrt(xs * xs + y[None, :] ** 2)
    norm = math.pi * a * a if model.pressure == "uniform" else 2.0 * math.pi * a * a / 3.0
    integrand = model.pressure_shape(r) / norm * model.spindle_speed_rad_s * r
    return np.trapezoid(integrand, xs, axis=0)


def cross_pass_cov(step_over_m: float, model: RemovalModel, samples: int = 1000) -> float:
    """CoV of the depth across infinitely many parallel passes ``step_over_m`` apart (one period
    sampled at ``samples`` points; ``pass_profile`` summed over the passes in reach)."""
    a = model.contact_spot_radius_m
    y = np.linspace(0.0, step_over_m, samples, endpoint=False)
    k = int(math.ceil(a / step_over_m)) + 1
    depth = sum(pass_profile(y + j * step_over_m, model) for j in range(-k, k + 1))
    return float(depth.std() / depth.mean())
