"""Ray tasks behind the ``concurrent.futures.Executor`` interface, for work that takes any
executor (``planners.program_planning.plan_program_in_pieces``: the pieces of a program on the
cluster the sweeps use)."""

from __future__ import annotations

import concurrent.futures
from collections.abc import Callable
from typing import Any


class RayTaskExecutor(concurrent.futures.Executor):
    """Each ``submit`` a Ray task (``ray.remote(fn)``) on the cluster at ``address`` (the
    sweeps' ``--address``: ``auto``, ``HOST:PORT``, ``ray://HOST:PORT``; ``None`` or
    ``local``: a Ray started here); ``shutdown`` disconnects. A task's exception is raised by
    its future's ``result()``, as a process pool's."""

    def __init__(self, address: str | None = None, num_cpus_per_task: float = 1.0) -> None:
        from baselines.sweep import check_address, check_ray, connect_ray

        check_ray()
        check_address(address)
        connect_ray(address)
        self._num_cpus = float(num_cpus_per_task)
        self._tasks: dict[Callable[..., Any], Any] = {}

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any
               ) -> concurrent.futures.Future:
        import ray

        task = self._tasks.get(fn)
        if task is None:
            task = self._tasks[fn] = ray.remote(num_cpus=self._num_cpus)(fn)
        return task.remote(*args, **kwargs).future()

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        import ray

        ray.shutdown()
