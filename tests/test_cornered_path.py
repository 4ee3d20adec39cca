"""The reference controller degrades gracefully where the path turns faster than the tool can
(issue #14): at least as good as the naive controller on path and speed error, within 10 % of it
on force RMSE (MuJoCo env, nominal scenario, one episode each), both on the paper's force loop
and on the tuned one (the tuned loop's dome weave is a strict xfail, see ``_TUNED_DOME_WEAVE``).

Before the fix the paper's law lost on every such path. It samples P̄'' once per 8 ms period (a
corner of a few mm aliases into a turn rate tens of times the path's), it moves only along the
tool Y axis (a lagging heading takes the tool off the path), its stiff attitude loop shakes the
pressed tool at every corner, and it slows the whole motion down when the wrist cannot keep the
heading. On the optimizer's dense path planned without the curvature bound (corners of 5 mm
radius at the waypoints; the plan shipped before): force RMSE 3.75 N against the naive controller's
0.76 N, speed error 48 % against 5.5 %; on the 25° zigzag: speed error 83 % against
9 %, path RMSE 2.8 mm against 1.1 mm; on the 45° zigzag it did not complete.

The zigzags are polylines on the blade through 8 vertices 30 mm apart turning 25° or 45° at each,
sampled every 1 mm on the surface (the spline through the samples rounds each corner over
~1 mm), at the planned task's 0.26 m/s: no planning, one IK for the start. The dome's weave at
0.26 m/s (the spline task, curvature up to 25 1/m) asks for 6.5 rad/s about the tool axis,
twice what the UR10's wrist can do.
"""

from __future__ import annotations

import numpy as np
import pytest

from baselines.evaluation import evaluate_episodes
from baselines.policies import naive_policy, reference_policy
from planners.cartesian_path import ArcLengthPath
from planners.controller import ControllerGains
from planners.parts import default_workpiece
from planners.programs.joint_waypoints import FinishingPath, joint_waypoints
from planners.robot import load_robot
from surface_finish_env.scenarios import make_scenario_env
from surface_finish_env.task import FinishingTask

SPEED = 0.26  # [m/s], the planned blade task's v_d
FORCE_RATIO = 1.10  # reference force RMSE <= this x the naive controller's


def zigzag_task(turn_deg: float, vertices: int = 8, segment_m: float = 0.03,
                spacing_m: float = 0.001) -> FinishingTask:
    """A polyline on the UR10 blade along its span, turning ±``turn_deg`` at each vertex."""
    robot = load_robot("ur10")
    workpiece = default_workpiece("ur10")
    x0, x1, y0, y1 = workpiece.surface.bounds_m
    centre = np.array([0.5 * (x0 + x1), 0.5 * (y0 + y1)])
    half = np.array([0.5 * (x1 - x0), 0.5 * (y1 - y0)])
    long_axis = int(np.argmax(half))
    half_turn = np.radians(turn_deg / 2.0)
    k = np.arange(vertices)
    u = (k - 0.5 * (vertices - 1)) * segment_m * np.cos(half_turn)  # along the span
    w = half[1 - long_axis] / 6.0 + np.where(k % 2 == 0, -0.5, 0.5) * segment_m * np.sin(half_turn)
    n = int(np.ceil(segment_m / spacing_m))
    f = np.arange(n) / n
    us = np.concatenate([u[i] + f * (u[i + 1] - u[i]) for i in range(vertices - 1)] + [u[-1:]])
    ws = np.concatenate([w[i] + f * (w[i + 1] - w[i]) for i in range(vertices - 1)] + [w[-1:]])

    def surface_point(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        xy = [a, b] if long_axis == 0 else [b, a]
        return workpiece.surface_point(centre[0] + xy[0], centre[1] + xy[1])

    points, normals = surface_point(us, ws)
    path = ArcLengthPath.from_points(points, SPEED, tool_axes_world=-normals)
    corners, corner_normals = surface_point(u, w)
    frames = FinishingPath.along(corners, corner_normals, np.gradient(corners, axis=0))
    q = joint_waypoints(robot, frames).q
    return FinishingTask(path, q[0].copy(), workpiece, q)


def _metrics(task, gains: ControllerGains, **env_options) -> dict[str, dict[str, float]]:
    env = make_scenario_env("nominal", robot="ur10", task=task, **env_options)
    out = {}
    for name, make in (("reference", reference_policy), ("naive", naive_policy)):
        out[name] = evaluate_episodes(env, make(env, gains), 1, seed=0).metrics
    env.close()
    return out


# With the tuned force loop the naive controller's force error on the dome's weave falls
# several-fold and the reference's does not: the reference's error there lies at 30-45 Hz
# (the pad's slide resonates at 45 Hz), in two stretches of the weave, already with the
# paper's gains, far above any force loop's bandwidth, and the stiffer loop amplifies it
# (docs/paper.md, "The force loop scheduled by contact phase").
_TUNED_DOME_WEAVE = pytest.mark.xfail(
    strict=True, reason="tuned loop: the reference's force error on the dome weave is at "
    "30-45 Hz, above the loop's bandwidth; the naive controller's is not")


@pytest.mark.parametrize("gains", [pytest.param(ControllerGains.paper(), id="paper"),
                                   pytest.param(ControllerGains(), id="tuned")])
@pytest.mark.parametrize("task", ["planned", "planned-waypoint-curve", "zigzag-25", "zigzag-45",
                                  "dome-weave"])
def test_reference_at_least_as_good_as_naive_on_cornered_paths(task, gains, request):
    if task == "dome-weave" and gains == ControllerGains():
        request.applymarker(_TUNED_DOME_WEAVE)
    path_task, env_options = task, {}
    if task == "dome-weave":
        path_task = "waypoint-curve"
        env_options = {"workpiece": "dome", "placement": None, "path_speed_mps": SPEED}
    if task.startswith("zigzag"):
        turn_deg = float(task.split("-")[1])
        path_task = zigzag_task(turn_deg)
        # the corners are there: mid-segment tangents of consecutive segments differ by the turn
        path = path_task.path
        mid = np.arange(0.5, 7.0) * path.duration_s / 7.0
        t = path.unit_tangent(mid)
        turns = np.degrees(np.arccos(np.clip(np.sum(t[1:] * t[:-1], axis=1), -1.0, 1.0)))
        np.testing.assert_allclose(turns, turn_deg, atol=0.1 * turn_deg)
    m = _metrics(path_task, gains, **env_options)
    ref, naive = m["reference"], m["naive"]
    assert ref["completion_rate"] == naive["completion_rate"] == 1.0
    assert ref["path_rmse_m"] <= naive["path_rmse_m"]
    assert ref["speed_rmse_rel"] <= naive["speed_rmse_rel"]
    assert ref["force_rmse_N"] <= FORCE_RATIO * naive["force_rmse_N"]
