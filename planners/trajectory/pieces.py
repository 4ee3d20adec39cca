"""A long finishing program planned in pieces: the time-optimal problem split at its turns.

A raster's passes carry the constant speed v_d; its turns are free (speed ≤ v_d). Split at a
waypoint inside each turn, with the tool at rest there (q̇ = q̈ = 0, eq. 4 at both ends of
every piece), the pieces are coupled only through v_d:

1. every piece is planned on its own (``plan_time_optimal``, pieces side by side in worker
   processes), each with its own largest speed v_c, its first solve without speed band rows
   (``speed_band_edges=False``: on the raster pieces the dense check asks for them on every
   interval anyway). A piece starts from the solution of the piece two before it (the pass
   before in the same direction) moved onto its waypoints, with that solve's multipliers
   (``moved_start``: stage by stage, a pass stage repeated or dropped where the two passes
   differ in length, as a dome's do; the first piece, which starts on a pass, from the
   third): neighbouring passes are near copies of each other, and IPOPT then needs a
   fraction of the iterations. The pieces form two chains that run side by side
   (``_predecessors``), the same for any number of workers, so the plan is too. A chain
   carries its first piece's local optimum along, and IPOPT finds local optima that depend on
   the start, so the piece that sets v_d is planned again from the starts it has not had
   (the guess, the pieces two before and after it) and keeps its fastest solution
   (``_improve_the_slowest``). A piece whose solve fails (from another's solution: within
   ``_WARM_MAX_ITERATIONS``) is planned again, after the first round, so that no chain waits
   for it, with v_d bounded by the slowest speed of the others, from the guess slowed to it
   (IPOPT from the plain guess ended in "Restoration_Failed" on the first piece of the
   cylinder's raster at a 60 mm margin, and solved so); the piece after it in its chain
   starts from the guess. Measured: docs/planner.md, "Chained pieces and slowed pieces" and
   "Moved starts across pass lengths";
2. v_d = min_c v_c, and each piece planned faster is slowed down uniformly to it
   (``_slowed``: t / r, q̇ × r, q̈ × r², r = v_d / v_c): the speed equality holds at v_d, the
   free stages stay ≤ v_d, the path (tube, curvature, eq. 7's l_p = v_d n_p Δt_p) is the
   same, and RNEA(q, r q̇, r² q̈) = g(q) + r² (τ − g(q)) lies between the gravity torque and
   the planned one, so it keeps the torque bound wherever gravity alone does (checked; a piece
   that breaks it is planned again with v_d bounded by it, ``speed_limit_mps``, from its
   solution slowed down, with that solve's multipliers, until all agree within
   ``_SPEED_RTOL``). Slowed down, a piece's turns are slower than a solve at v_d would make
   them (that solve minimizes T_f again); ``faster_pieces="replanned"`` plans every faster
   piece again so;
3. the pieces are joined at their shared rest nodes.

Every piece holds the tool to its pieces of the whole program's waypoint curve
(``tool_curve``), so the joined trajectory satisfies every constraint of the single problem
over the whole program: it is a feasible point of that problem, with rest imposed at the
split waypoints (the pieces agree on v_d within ``_SPEED_RTOL``). Its v_d is therefore at most
the single problem's global optimum and its T_f at least that, by the time the tool takes to
stop and restart in each split turn. IPOPT finds local optima of this nonconvex problem, and
on the blade rasters the pieces' v_d is the higher one (``tests/test_pieces.py``
compares the two; figures: docs/planner.md, "Planning in pieces",
``benchmarks/bench_planner.py --programs``). The cost is linear in the program's length by
construction.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np
from scipy.interpolate import CubicSpline

from planners.errors import PlanningError
from planners.robot import RobotModel
from planners.trajectory import (
    OptimalTrajectory,
    SolverStats,
    distance_to_curve,
    waypoint_curve,
)
from planners.trajectory.collocation import (
    DEFAULT_TORQUE_FRACTION,
    plan_time_optimal,
    validate_waypoints,
)
from planners.trajectory.dynamics import build_dynamics
from planners.trajectory.moved_start import moved_onto, stage_map
from planners.worker_pool import process_pool

FASTER_PIECES = ("slowed", "replanned")  # what becomes of the pieces faster than the slowest
MIN_STAGES_PER_PIECE = 8  # a split is skipped where it would leave a shorter piece
_SPEED_RTOL = 1e-4  # pieces whose v_d is this much above the slowest one's are planned again
_MAX_ROUNDS = 3  # rounds of slowing down (or planning again) the faster pieces
# a piece started from another's solution needs a fraction of a start from the guess; one
# that runs past this many iterations has failed (planned again bounded, module docstring)
_WARM_MAX_ITERATIONS = 150
_IMPROVE_ROUNDS = 3  # rounds of planning the slowest piece again from other starts


@dataclass(frozen=True)
class ProgramPieces:
    """Where a program is split: ``bounds`` (M+1,) waypoint indices, piece m from
    ``bounds[m]`` to ``bounds[m + 1]`` (shared)."""

    bounds: np.ndarray

    @property
    def n_pieces(self) -> int:
        return int(self.bounds.size - 1)


def split_at_turns(constant_speed_stages: Sequence[bool] | np.ndarray,
                   min_stages: int = MIN_STAGES_PER_PIECE) -> ProgramPieces:
    """Split waypoints: the middle waypoint of each run of free stages (a turn) between two
    runs of constant-speed stages, where the turn has at least two stages (the split waypoint
    then lies inside it) and both pieces keep at least ``min_stages`` stages."""
    flags = np.asarray(constant_speed_stages, dtype=bool)
    n_stages = flags.size
    splits = []
    p = 0
    while p < n_stages:
        if flags[p]:
            p += 1
            continue
        end = p
        while end < n_stages and not flags[end]:
            end += 1
        interior = p > 0 and end < n_stages  # a turn between two passes
        if interior and end - p >= 2:
            splits.append(p + (end - p) // 2)
        p = end
    bounds = [0]
    for w in splits:
        if w - bounds[-1] >= min_stages and n_stages - w >= min_stages:
            bounds.append(w)
    bounds.append(n_stages)
    return ProgramPieces(np.asarray(bounds, dtype=int))


def plan_program_in_pieces(
    robot: RobotModel,
    waypoints_q: np.ndarray,
    constant_speed_stages: Sequence[bool] | np.ndarray,
    *,
    workers: int = 2,
    executor: concurrent.futures.Executor | None = None,
    pieces: ProgramPieces | None = None,
    intervals_per_stage: int = 10,
    faster_pieces: str = "slowed",
    progress: Callable[[str], None] | None = None,
    **planner_options,
) -> OptimalTrajectory:
    """Minimum-time trajectory of a program (waypoints (N+1, nq) [rad], one constant-speed
    flag per stage) planned piece by piece (module docstring), up to ``workers`` pieces at a
    time in processes (1: in this process), or as tasks of ``executor`` where one is given
    (any ``concurrent.futures.Executor``, e.g. Ray tasks on a cluster: ``workers`` is then
    unused; the pieces and their rounds are the same, so is the plan). A piece that starts
    from another's solution waits for it, so two chains and the pieces that start from the
    guess run side by side. ``progress`` receives a line per planned piece.
    ``faster_pieces`` (one of ``FASTER_PIECES``): ``"slowed"`` (default) slows the pieces
    planned faster than the slowest down to its v_d (module docstring, 2.),
    ``"replanned"`` plans each of them again with v_d bounded by it, from its solution slowed
    down: minimum T_f at that v_d (faster turns), at the cost of those solves.
    ``planner_options`` go to every ``plan_time_optimal``
    call (not ``constant_speed_stages``, ``speed_limit_mps``, ``initial_trajectory``,
    ``tool_curve``: set per piece; ``speed_band_edges`` is ``False`` unless given).

    Returns the joined ``OptimalTrajectory``: its stats sum iterations, solves, variables and
    constraints over the pieces, ``solve_time_s`` is the wall time of all rounds and the
    status is the worst piece's.

    Raises:
        PlanningError: bad input, a piece that fails on its own and again with v_d bounded
            (naming the piece and its status), or a program without a split turn (plan it
            with ``plan_time_optimal``).
    """
    for key in ("constant_speed_stages", "speed_limit_mps", "initial_trajectory", "tool_curve"):
        if key in planner_options:
            raise PlanningError(f"plan_program_in_pieces sets {key} per piece; do not pass it")
    if faster_pieces not in FASTER_PIECES:
        raise PlanningError(f"faster_pieces must be one of {FASTER_PIECES}, got "
                            f"{faster_pieces!r}")
    if not isinstance(workers, int) or workers < 1:
        raise PlanningError(f"workers must be a positive int, got {workers!r}")
    if not isinstance(intervals_per_stage, (int, np.integer)) or intervals_per_stage < 1:
        raise PlanningError(f"intervals_per_stage must be a positive int, got "
                            f"{intervals_per_stage!r}")
    t_start = time.perf_counter()
    waypoints = validate_waypoints(robot, waypoints_q)
    flags = np.asarray(constant_speed_stages)
    if flags.shape != (len(waypoints) - 1,) or flags.dtype != bool:
        raise PlanningError(f"constant_speed_stages must be {len(waypoints) - 1} bools (one per "
                            f"stage), got {np.shape(flags)} of {flags.dtype}")
    pieces = split_at_turns(flags) if pieces is None else pieces
    bounds = np.asarray(pieces.bounds, dtype=int)
    if bounds[0] != 0 or bounds[-1] != len(flags) or np.any(np.diff(bounds) < 1):
        raise PlanningError(f"pieces.bounds must rise from 0 to {len(flags)}, got {bounds}")
    if bounds.size < 3:
        raise PlanningError("the program has no turn to split it at (a turn of two or more "
                            "free stages between two passes, pieces of at least "
                            f"{MIN_STAGES_PER_PIECE} stages): plan it with plan_time_optimal")
    points_tcp = np.array([robot.tcp_pose(q).translation for q in waypoints])
    curve = waypoint_curve(points_tcp)
    options = {"speed_band_edges": False, **planner_options}  # module docstring, 1.
    jobs = [dict(waypoints_q=waypoints[a:b + 1], constant_speed_stages=flags[a:b],
                 tool_curve=_curve_pieces(curve, a, b), intervals_per_stage=intervals_per_stage,
                 **options) for a, b in zip(bounds[:-1], bounds[1:], strict=True)]

    with (_pool(workers, len(jobs)) if executor is None
          else contextlib.nullcontext(executor)) as pool:
        failed: dict[int, PlanningError] = {}
        final, starts = _run_chained(pool, min(workers, len(jobs)) if executor is None
                                     else len(jobs), robot, jobs, progress, failed)
        all_solves = [t for t in final if t is not None]
        if all_solves:
            all_solves += _improve_the_slowest(pool, robot, jobs, final, starts, progress)
        if failed:  # again from the guess slowed to the slowest piece's speed, v_d bounded
            if not all_solves:
                raise failed[min(failed)]
            speed = min(t.speed_mps for t in final if t is not None)
            again = sorted(failed)
            retried = _run(pool, robot, [{**jobs[i], "speed_limit_mps": speed} for i in again],
                           again, progress, f"failed free, v_d <= {speed:.4f} m/s")
            all_solves += retried
            for i, t in zip(again, retried, strict=True):
                final[i] = t
        tau_max = options.get("torque_fraction", DEFAULT_TORQUE_FRACTION) * robot.effort_limits
        dyn = build_dynamics(robot.model, robot.tcp_frame_id)
        all_solves += _at_the_slowest_speed(pool, robot, dyn, jobs, final, faster_pieces,
                                            tau_max, progress)
    return _join(dyn, final, all_solves, curve, time.perf_counter() - t_start)


def _curve_pieces(curve: CubicSpline, a: int, b: int) -> CubicSpline:
    """The pieces a … b−1 of ``curve`` (stages a … b−1 of the program)."""
    return CubicSpline.construct_fast(curve.c[:, a:b].copy(), curve.x[a:b + 1].copy(),
                                      extrapolate=True)


def _at_the_slowest_speed(pool, robot: RobotModel, dyn, jobs: list[dict],
                          final: list[OptimalTrajectory], faster_pieces: str,
                          tau_max: np.ndarray, progress: Callable[[str], None] | None
                          ) -> list[OptimalTrajectory]:
    """Module docstring, 2.: the pieces faster than the slowest slowed down to its v_d
    (``faster_pieces="slowed"``) where that keeps ``tau_max`` [N m], else planned again with
    v_d bounded by it, until all agree (``final`` in place; ``dyn``: the robot's
    ``CasadiDynamics``). Returns the extra solves."""
    extra: list[OptimalTrajectory] = []
    for _ in range(_MAX_ROUNDS):
        speed = min(t.speed_mps for t in final)
        again = []
        for i, t in enumerate(final):
            if t.speed_mps > speed * (1.0 + _SPEED_RTOL):
                slowed = _slowed(dyn, t, speed)
                if faster_pieces == "slowed" and _within_torque(slowed, tau_max):
                    final[i] = slowed
                else:  # planned again, v_d bounded
                    again.append(i)
        if not again:
            return extra
        limited = _run(pool, robot, [{**jobs[i], "speed_limit_mps": speed,
                                      "initial_trajectory": final[i]} for i in again],
                       again, progress, f"v_d <= {speed:.4f} m/s")
        extra += limited
        for i, t in zip(again, limited, strict=True):
            final[i] = t
    raise PlanningError(f"the pieces' speeds did not settle in {_MAX_ROUNDS} rounds: "
                        f"{[round(t.speed_mps, 6) for t in final]} m/s")


def _slowed(dyn, trajectory: OptimalTrajectory, speed_mps: float) -> OptimalTrajectory:
    """``trajectory`` slowed down uniformly to v_d = ``speed_mps`` (module docstring, 2.): the
    same path, t / r, q̇ × r, q̈ × r² (r = v_d / v_c), the torques RNEA of those."""
    r = speed_mps / trajectory.speed_mps

    def torques(q, qd, qdd):
        return np.asarray(dyn.rnea.map(q.shape[0])(q.T, qd.T, qdd.T)).T

    qd_grid, qdd_grid = r * trajectory.qd_grid, r**2 * trajectory.qdd_grid
    qd_mid, qdd_mid = r * trajectory.qd_mid, r**2 * trajectory.qdd_mid
    return replace(
        trajectory, speed_mps=float(speed_mps), stage_dt_s=trajectory.stage_dt_s / r,
        t_grid=trajectory.t_grid / r, qd_grid=qd_grid, qdd_grid=qdd_grid, qd_mid=qd_mid,
        qdd_mid=qdd_mid, tau_grid=torques(trajectory.q_grid, qd_grid, qdd_grid),
        tau_mid=torques(trajectory.q_mid, qd_mid, qdd_mid),
        tcp_speed_grid_mps=r * trajectory.tcp_speed_grid_mps, warm_start=None)


def _within_torque(trajectory: OptimalTrajectory, tau_max: np.ndarray) -> bool:
    """|τ| ≤ ``tau_max`` at the grid points and midpoints (the planner's rows)."""
    return bool(np.all(np.abs(trajectory.tau_grid) <= tau_max)
                and np.all(np.abs(trajectory.tau_mid) <= tau_max))


def _plan_piece(robot: RobotModel, job: dict) -> OptimalTrajectory:
    return plan_time_optimal(robot, **job)


@contextlib.contextmanager
def _pool(workers: int, n_jobs: int):
    """Worker processes for the pieces (``None``: plan them in this process). Spawned, not
    forked (CasADi's and MUMPS's state); a script that calls this needs the
    ``if __name__ == "__main__":`` guard, as any spawning one."""
    if workers == 1 or n_jobs == 1:
        yield None
        return
    with process_pool(min(workers, n_jobs), "spawn") as pool:  # Ctrl-C ends the workers
        yield pool


def _run(pool, robot: RobotModel, jobs: list[dict], names: list[int],
         progress: Callable[[str], None] | None, label: str,
         failed: dict[int, PlanningError] | None = None) -> list[OptimalTrajectory | None]:
    """Plan ``jobs`` (pieces ``names``), in ``pool`` if there is one; results in job order.
    A piece's ``PlanningError`` ends the plan, or, given ``failed``, is kept there by job
    index (its result ``None``)."""
    results: list[OptimalTrajectory | None] = [None] * len(jobs)

    def done(i: int, result) -> None:
        if failed is None:
            trajectory = _piece_or_error(names[i], result)
        else:
            trajectory = _run_one(names[i], result, progress, label, failed, key=i)
            if trajectory is None:
                return
        results[i] = trajectory
        if progress is not None:
            finished = sum(r is not None for r in results) + len(failed or ())
            progress(f"{_progress_line(names[i], trajectory, label)} [{finished}/{len(jobs)}]")

    if pool is None:
        for i, job in enumerate(jobs):
            done(i, lambda job=job: _plan_piece(robot, job))
        return results
    futures = {pool.submit(_plan_piece, robot, job): i for i, job in enumerate(jobs)}
    try:
        for future in concurrent.futures.as_completed(futures):
            i = futures[future]
            done(i, future.result)
    except BaseException:
        for future in futures:  # a failed piece ends the plan: drop the queued ones
            future.cancel()
        raise
    return results


def _predecessors(jobs: list[dict]) -> list[int | None]:
    """Piece i's start: piece i − 2 (the pass before in the same direction) where its solution
    can be moved onto piece i (``_stages_between``), else piece i + 2 where that one's can and
    does not start from piece i (a raster's first piece, which starts on a pass, from the
    third), else ``None`` (the spline guess). Two chains side by side (even and odd pieces),
    the same for any number of workers, so the plan is too. (A chain carries its first
    piece's local optimum along: chains grown from the middle of the blade's raster, whose
    first odd piece found a slower one, planned the blade slower; docs/planner.md.)"""
    before = [i - 2 if i >= 2 and _stages_between(jobs, i - 2, i) is not None else None
              for i in range(len(jobs))]
    # from a later piece only where i has no earlier start: starts from later pieces go up
    # only, the others down only, so they close no loop
    for i in range(len(jobs) - 2):
        if before[i] is None and before[i + 2] != i \
                and _stages_between(jobs, i + 2, i) is not None:
            before[i] = i + 2
    return before


def _stages_between(jobs: list[dict], source: int, target: int) -> np.ndarray | None:
    """The source stage of each of piece ``target``'s stages (``moved_start.stage_map``), or
    ``None`` where piece ``source``'s solution cannot start it."""
    return stage_map(jobs[source]["constant_speed_stages"], jobs[target]["constant_speed_stages"])


def _run_chained(pool, parallel: int, robot: RobotModel, jobs: list[dict],
                 progress: Callable[[str], None] | None,
                 failed: dict[int, PlanningError]
                 ) -> tuple[list[OptimalTrajectory | None], list[set]]:
    """The first round (module docstring, 1.): each piece started from its predecessor's
    solution moved onto its waypoints (``_predecessors``, ``moved_start``; at most
    ``_WARM_MAX_ITERATIONS`` iterations), or from the guess where it has none or its
    predecessor failed; up to ``parallel`` pieces at a time in ``pool`` (``None``: in order in
    this process). A piece that fails is not planned again in this round (its error in
    ``failed``; the caller plans it again with v_d bounded), so a chain never waits for a
    piece planned twice. Results in job order, and each piece's starts so far (a set of
    ``_start_key``)."""
    before = _predecessors(jobs)
    after: dict[int, list[int]] = {}  # the pieces that start from each piece
    for i, j in enumerate(before):
        if j is not None:
            after.setdefault(j, []).append(i)
    results: list[OptimalTrajectory | None] = [None] * len(jobs)
    running: dict = {}
    starts: list[set] = [set() for _ in jobs]
    ready = [i for i, j in enumerate(before) if j is None]

    def job_of(i: int) -> dict:
        start = None if before[i] is None or results[before[i]] is None else before[i]
        starts[i].add(_start_key(start, results))
        if start is None:
            return jobs[i]
        return _started_from(jobs[i], results[start], _stages_between(jobs, start, i))

    def done(i: int, outcome) -> None:
        results[i] = _run_one(i, outcome, progress, "free", failed)
        finished = sum(r is not None for r in results) + len(failed)
        if results[i] is not None and progress is not None:
            progress(f"{_progress_line(i, results[i], 'free')} [{finished}/{len(jobs)}]")
        ready.extend(after.get(i, ()))
        ready.sort()

    try:
        while ready or running:
            while ready and (pool is None or len(running) < parallel):
                i = ready.pop(0)
                job = job_of(i)
                if pool is None:
                    done(i, lambda job=job: _plan_piece(robot, job))
                else:
                    running[pool.submit(_plan_piece, robot, job)] = i
            if running:
                finished, _ = concurrent.futures.wait(
                    running, return_when=concurrent.futures.FIRST_COMPLETED)
                for future in sorted(finished, key=lambda f: running[f]):
                    done(running.pop(future), future.result)
    except BaseException:
        for future in running:  # a failed plan: drop the queued ones
            future.cancel()
        raise
    return results, starts


def _start_key(start: int | None, results: list[OptimalTrajectory | None]) -> tuple:
    """A start: the guess (``None``), or piece ``start``'s solution as it is now."""
    return (None,) if start is None else (start, results[start].speed_mps,
                                          results[start].duration_s)


def _started_from(job: dict, start: OptimalTrajectory, stages: np.ndarray) -> dict:
    """``job`` started from ``start`` (another piece's solution, its stage ``stages[p]`` for
    stage p) moved onto its waypoints (``moved_start.moved_onto``), at most
    ``_WARM_MAX_ITERATIONS`` IPOPT iterations; a failed solve is not repeated without the
    multipliers (the piece is planned again bounded, module docstring)."""
    limit = min(job.get("max_iterations", _WARM_MAX_ITERATIONS), _WARM_MAX_ITERATIONS)
    return {**job, "initial_trajectory": moved_onto(start, stages, job["waypoints_q"]),
            "max_iterations": limit, "retry_without_multipliers": False}


def _improve_the_slowest(pool, robot: RobotModel, jobs: list[dict],
                         final: list[OptimalTrajectory | None], starts: list[set],
                         progress: Callable[[str], None] | None) -> list[OptimalTrajectory]:
    """The piece that sets v_d planned again from the starts it has not had (the guess, and
    the solutions of the pieces two before and after it moved onto it, as they are now):
    IPOPT finds local optima, and which one depends on the start. The fastest solution is
    kept (``final`` in place); repeated while that raises the slowest speed, at most
    ``_IMPROVE_ROUNDS`` times. Returns the extra solves."""
    extra: list[OptimalTrajectory] = []
    for _ in range(_IMPROVE_ROUNDS):
        solved = [i for i, t in enumerate(final) if t is not None]
        i = min(solved, key=lambda k: final[k].speed_mps)
        options = [s for s in (None, i - 2, i + 2) if (
            s is None or (0 <= s < len(jobs) and final[s] is not None
                          and _stages_between(jobs, s, i) is not None))
            and _start_key(s, final) not in starts[i]]
        if not options:
            break
        starts[i].update(_start_key(s, final) for s in options)
        tries = [jobs[i] if s is None
                 else _started_from(jobs[i], final[s], _stages_between(jobs, s, i))
                 for s in options]
        label = "again from " + ", ".join("the guess" if s is None else f"piece {s}"
                                          for s in options)
        outcomes = _run(pool, robot, tries, [i] * len(options), progress, label, {})
        tried = [t for t in outcomes if t is not None]
        extra += tried
        best = max(tried, key=lambda t: t.speed_mps, default=None)
        if best is None or best.speed_mps <= final[i].speed_mps:
            break
        final[i] = best
    return extra


def _run_one(index: int, outcome, progress: Callable[[str], None] | None, label: str,
             failed: dict[int, PlanningError], key: int | None = None
             ) -> OptimalTrajectory | None:
    """Piece ``index``'s result, or ``None`` with its error kept in ``failed`` under ``key``
    (default ``index``)."""
    try:
        return _piece_or_error(index, outcome)
    except PlanningError as exc:
        failed[index if key is None else key] = exc
        if progress is not None:
            progress(f"{exc} ({label})")
        return None


def _progress_line(index: int, trajectory: OptimalTrajectory, label: str) -> str:
    status = trajectory.stats.status
    return (f"piece {index} ({label}): v_d {trajectory.speed_mps:.4f} m/s, "
            f"{trajectory.stats.iterations} iterations"
            f"{'' if status == 'Solve_Succeeded' else ', ' + status}")


def _piece_or_error(index: int, result) -> OptimalTrajectory:
    try:
        return result()
    except PlanningError as exc:
        raise PlanningError(f"piece {index} of the program: {exc}") from exc
    except concurrent.futures.process.BrokenProcessPool as exc:
        raise PlanningError(f"piece {index} of the program: its worker process died ({exc})"
                            ) from exc


def _join(dyn, pieces: list[OptimalTrajectory], all_solves: list[OptimalTrajectory],
          curve: CubicSpline, solve_wall: float) -> OptimalTrajectory:
    """One trajectory from pieces that meet at rest nodes (the shared node kept once);
    ``dyn``: the robot's ``CasadiDynamics`` (its TCP for the deviation figure)."""
    offsets = np.concatenate([[0.0], np.cumsum([p.duration_s for p in pieces])])
    grid_offsets = np.concatenate([[0], np.cumsum([p.t_grid.size - 1 for p in pieces])])

    def grid(name):  # per-node arrays: the first node of every later piece is dropped
        return np.concatenate([getattr(p, name)[(1 if i else 0):]
                               for i, p in enumerate(pieces)])

    def mid(name):
        return np.concatenate([getattr(p, name) for p in pieces])

    t_grid = np.concatenate([(p.t_grid + offsets[i])[(1 if i else 0):]
                             for i, p in enumerate(pieces)])
    waypoint_index = np.concatenate([(p.waypoint_index + grid_offsets[i])[(1 if i else 0):]
                                     for i, p in enumerate(pieces)])
    constrained = grid("speed_constrained")
    statuses = [p.stats.status for p in all_solves]
    worst = next((s for s in statuses if s != "Solve_Succeeded"), statuses[0])
    stats = SolverStats(
        status=worst, success=all(p.stats.success for p in all_solves),
        iterations=sum(p.stats.iterations for p in all_solves), solve_time_s=solve_wall,
        build_time_s=sum(p.stats.build_time_s for p in all_solves),
        n_variables=sum(p.stats.n_variables for p in pieces),
        n_constraints=sum(p.stats.n_constraints for p in pieces),
        solves=sum(p.stats.solves for p in all_solves))
    joined = OptimalTrajectory(
        speed_mps=float(min(p.speed_mps for p in pieces)),
        stage_dt_s=mid("stage_dt_s"), intervals_per_stage=mid("intervals_per_stage"),
        t_grid=t_grid, q_grid=grid("q_grid"), qd_grid=grid("qd_grid"),
        qdd_grid=grid("qdd_grid"), tau_grid=grid("tau_grid"), q_mid=mid("q_mid"),
        qd_mid=mid("qd_mid"), qdd_mid=mid("qdd_mid"), tau_mid=mid("tau_mid"),
        waypoint_index=waypoint_index, speed_constrained=constrained,
        tcp_speed_grid_mps=grid("tcp_speed_grid_mps"), max_path_deviation_m=np.nan,
        stats=stats,
        max_path_curvature_per_m=float(max(p.max_path_curvature_per_m for p in pieces)))
    q_dense = joined.sample(joined.dense_times(10)).q
    p_dense = np.asarray(dyn.tcp.map(q_dense.shape[0])(q_dense.T, np.zeros_like(q_dense.T))[0]).T
    deviation = float(np.max(distance_to_curve(curve, p_dense)))
    return replace(joined, max_path_deviation_m=deviation)
