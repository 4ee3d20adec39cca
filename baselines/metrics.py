"""Episode metrics of a finishing run, from the signals the env reports at each step."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class EpisodeLog:
    """Per-step signals of one episode (append one value per env step)."""

    dt: float  # control period [s]
    speed_target_mps: float  # v_d
    path_length_m: float
    force_target_N: float
    time_s: list[float] = field(default_factory=list)
    normal_force_N: list[float] = field(default_factory=list)  # true contact force, raw
    filtered_normal_force_N: list[float] = field(default_factory=list)  # 70 Hz low-passed
    in_contact: list[bool] = field(default_factory=list)
    path_error_m: list[float] = field(default_factory=list)
    speed_mps: list[float] = field(default_factory=list)
    arc_length_m: list[float] = field(default_factory=list)  # s = s̄ v_d travelled
    tool_axis_error_rad: list[float] = field(default_factory=list)
    onset_velocities_mps: list[float] = field(default_factory=list)
    completed: bool = False
    finished_fraction: float = 0.0  # of the path's length, in contact and on the path (env)

    def record(self, info: dict) -> None:
        """Append the signals of one ``env.step`` info dict."""
        self.time_s.append(info["time_s"])
        self.normal_force_N.append(info["normal_force_N"])
        self.filtered_normal_force_N.append(info["filtered_normal_force_N"])
        self.in_contact.append(info["in_contact"])
        self.path_error_m.append(info["path_error_m"])
        self.speed_mps.append(info["speed_mps"])
        self.arc_length_m.append(info["progress"] * self.path_length_m)
        self.tool_axis_error_rad.append(info["tool_axis_error_rad"])
        if "contact_onset_normal_velocity_mps" in info:
            self.onset_velocities_mps.append(info["contact_onset_normal_velocity_mps"])
        self.finished_fraction = info["finished_fraction"]
        if info.get("is_success"):
            self.completed = True


def removal_profile(
    arc_length_m: np.ndarray, normal_force_N: np.ndarray, in_contact: np.ndarray, dt: float,
    path_length_m: float, spot_radius_m: float = 0.01, bin_m: float = 0.001,
) -> tuple[np.ndarray, np.ndarray]:
    """Material removed along the path by Preston's law, up to a constant.

    Preston: removal rate = k p v_rel, with v_rel the sliding speed between pad and part. For
    a spinning pad v_rel is the spindle's (constant, ≫ feed), so the depth removed is
    proportional to force × time under the pad: each in-contact step spreads F dt evenly over
    the contact spot, ±``spot_radius_m`` of arc length around where the tool is. At constant
    force and feed speed the profile is flat. Returns (bin centres [m], removal [N s / m]).
    """
    edges = np.arange(-spot_radius_m, path_length_m + spot_radius_m + bin_m, bin_m)
    contact = np.asarray(in_contact, dtype=bool)
    arc = np.asarray(arc_length_m, dtype=float)
    force = np.asarray(normal_force_N, dtype=float)
    # The tool sweeps from the previous step's arc length to this one during a step: spread
    # each step's F dt over that stretch (10 sub-samples), not onto one point.
    sub = 10
    previous = np.concatenate([arc[:1], arc[:-1]])
    frac = (np.arange(sub) + 0.5) / sub
    swept = previous[:, None] + (arc - previous)[:, None] * frac[None, :]
    weights = np.repeat((force * dt * contact)[:, None] / sub, sub, axis=1)
    dwell, _ = np.histogram(swept.ravel(), bins=edges, weights=weights.ravel())
    width = max(1, int(round(2.0 * spot_radius_m / bin_m)))
    removal = np.convolve(dwell, np.full(width, 1.0 / (width * bin_m)), mode="same")
    return 0.5 * (edges[1:] + edges[:-1]), removal


def removal_uniformity_cov(
    arc_length_m: np.ndarray, normal_force_N: np.ndarray, in_contact: np.ndarray, dt: float,
    path_length_m: float, trim: float = 0.05, spot_radius_m: float = 0.01,
) -> float:
    """Coefficient of variation (std / mean) of ``removal_profile`` along the path, without
    the first and last ``trim`` fraction of its length (where the tool starts and stops)."""
    centres, removal = removal_profile(arc_length_m, normal_force_N, in_contact, dt,
                                       path_length_m, spot_radius_m)
    keep = (centres >= trim * path_length_m) & (centres <= (1.0 - trim) * path_length_m)
    removal = removal[keep]
    mean = removal.mean() if removal.size else 0.0
    return float(removal.std() / mean) if mean > 0 else float("inf")


def episode_metrics(log: EpisodeLog, trim: float = 0.05) -> dict[str, float]:
    """The metrics of one episode.

    Tracking figures (force RMSE and mean, path, speed, tool axis) are steady-state: over the
    in-contact steps in the middle of the path, without the first and last ``trim`` fraction
    of its length, where the tool starts from and comes to rest. Maxima (force, path error)
    and the impact velocity cover every in-contact step of the episode, landings included.
    The filtered force is the sensor's reading without noise or bias through the paper's
    2nd-order 70 Hz low-pass; the raw force is MuJoCo's contact force at the control rate.
    """
    contact = np.asarray(log.in_contact, dtype=bool)
    arc = np.asarray(log.arc_length_m)
    steady = contact & (arc >= trim * log.path_length_m) & (arc <= (1 - trim) * log.path_length_m)
    f_raw = np.asarray(log.normal_force_N)
    f_filt = np.asarray(log.filtered_normal_force_N)
    path_error = np.asarray(log.path_error_m)
    speed = np.asarray(log.speed_mps)[steady]
    target = log.force_target_N

    def rms(x: np.ndarray) -> float:
        return float(np.sqrt(np.mean(np.square(x)))) if x.size else float("nan")

    def stat(fn, x: np.ndarray) -> float:
        return float(fn(x)) if x.size else float("nan")

    return {
        "completion_rate": float(log.completed),
        "force_rmse_N": rms(f_filt[steady] - target),
        "force_mean_N": stat(np.mean, f_filt[steady]),
        "force_max_N": stat(np.max, f_filt[contact]),
        "force_rmse_raw_N": rms(f_raw[steady] - target),
        "force_mean_raw_N": stat(np.mean, f_raw[steady]),
        "force_max_raw_N": stat(np.max, f_raw[contact]),
        "path_rmse_m": rms(path_error[steady]),
        "path_max_m": stat(np.max, path_error[contact]),
        "speed_mean_mps": stat(np.mean, speed),
        "speed_rmse_rel": rms(speed / log.speed_target_mps - 1.0),
        "tool_axis_error_rad": rms(np.asarray(log.tool_axis_error_rad)[steady]),
        "impact_normal_velocity_mps": max(log.onset_velocities_mps, default=0.0),
        "removal_uniformity_cov": removal_uniformity_cov(
            arc, f_raw, contact, log.dt, log.path_length_m, trim=trim),
        "contact_fraction": float(contact.mean()) if contact.size else 0.0,
        "finished_fraction": float(log.finished_fraction),
    }


def average_metrics(per_episode: list[dict[str, float]]) -> dict[str, float]:
    """Mean of each metric over episodes (flat keys), plus ``episodes``; the impact velocity
    is the worst over episodes. A metric undefined in one episode (NaN: e.g. no contact) is
    undefined in the mean, not averaged over the other episodes (``null_reasons`` says why)."""
    keys = per_episode[0].keys()
    out = {k: float(np.mean([m[k] for m in per_episode])) for k in keys}
    out["impact_normal_velocity_mps"] = max(m["impact_normal_velocity_mps"] for m in per_episode)
    out["episodes"] = len(per_episode)
    return out


_UNDEFINED_BECAUSE = (
    (("force_max", "path_max"), "no in-contact step in at least one episode"),
    (("force_", "path_rmse", "speed_", "tool_axis"),
     "no in-contact step in the middle of the path (between the first and last 5 % of its "
     "length) in at least one episode"),
    (("removal_",), "no material removed (no contact) in at least one episode"),
)


def null_reasons(metrics: dict[str, float]) -> dict[str, str]:
    """Why each non-finite metric has no value, by key: written as JSON ``null``."""
    out = {}
    for key, value in metrics.items():
        if isinstance(value, float) and not np.isfinite(value):
            out[key] = next((why for prefixes, why in _UNDEFINED_BECAUSE
                             if key.startswith(prefixes)), "undefined")
    return out
