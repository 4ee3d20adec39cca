"""Re-plan the shipped default tasks: ``python scripts/regenerate_planned_tasks.py``."""

from __future__ import annotations

import argparse

from planners.robot import load_robot
from surface_finish_env.planned_task import (
    plan_weave_task,
    shipped_planner_options,
    shipped_task_file,
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--robots", nargs="+", default=["ur10", "ur5"])
    args = parser.parse_args()
    for name in args.robots:
        data, trajectory = plan_weave_task(load_robot(name), **shipped_planner_options())
        file = shipped_task_file(name)
        data.save(file)
        print(f"{name}: v_d = {data.speed_mps:.4f} m/s, T = {data.duration_s:.3f} s, "
              f"{trajectory.stats.iterations} IPOPT iterations -> {file}")


if __name__ == "__main__":
    main()
