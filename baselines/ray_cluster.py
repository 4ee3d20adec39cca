"""Access to a Ray cluster (``pip install -e '.[scale]'``): the address check, the
connection, and Ray tasks behind the ``concurrent.futures.Executor`` interface.

An address is ``auto`` (the cluster started on this machine with ``ray start --head``),
``HOST:PORT`` (its GCS address), ``ray://HOST:PORT`` (Ray Client) or ``local`` / ``None`` (a Ray
started here). Ray is imported inside the functions: importing this module needs no Ray, and a
missing Ray is ``ScaleExtraMissingError`` before anything runs. Users: the sweeps
(``baselines.sweep``), evaluation on Ray actors (``baselines.evaluation.evaluate_episodes_ray``)
and a program's pieces as Ray tasks (``RayTaskExecutor``, ``finish --address``).
"""

from __future__ import annotations

import concurrent.futures
import importlib.util
import re
from collections.abc import Callable
from typing import Any

INSTALL_HINT = "pip install -e '.[scale]'"
_ADDRESS = re.compile(r"^(auto|local|(ray://)?[A-Za-z0-9_.\-\[\]:]+:\d+)$")


class ScaleExtraMissingError(ImportError):
    """Ray Tune (the ``scale`` extra) is not installed."""


class RayAddressError(ValueError):
    """``address`` is not a Ray address, or no Ray cluster answers there."""


def check_ray() -> None:
    """``ScaleExtraMissingError`` unless ``ray.tune`` can be imported."""
    if importlib.util.find_spec("ray") is None:
        raise ScaleExtraMissingError(f"Ray (Ray Tune) is not installed: "
                                     f"{INSTALL_HINT} (or pip install 'ray[tune]')")
    try:
        import ray.tune  # noqa: F401
    except ImportError as exc:
        raise ScaleExtraMissingError(f"Ray is installed but ray.tune cannot be imported ({exc})"
                                     f": {INSTALL_HINT}") from exc


def check_address(address: str | None) -> str | None:
    """``address`` if it has the form of a Ray address (``auto``, ``local``, ``HOST:PORT``,
    ``ray://HOST:PORT``) or is None; ``RayAddressError`` otherwise."""
    if address is None or _ADDRESS.match(address):
        return address
    raise RayAddressError(f"--address {address!r} is not a Ray address: use auto (the cluster "
                          "started on this machine with `ray start --head`), HOST:PORT (its "
                          "GCS address) or ray://HOST:PORT (Ray Client, port 10001)")


def connect_ray(address: str | None) -> None:
    """Join the Ray cluster at ``address`` (``None``: a new local Ray); ``RayAddressError``
    naming the address where that fails."""
    import ray

    kwargs = {"include_dashboard": False, "configure_logging": False, "log_to_driver": True}
    try:
        # "local": always a new Ray here (None would join a cluster found on this machine)
        ray.init(address=address or "local", **kwargs)
    except (ConnectionError, ValueError, RuntimeError, TimeoutError) as exc:
        ray.shutdown()
        raise RayAddressError(f"cannot connect to Ray at --address {address}: "
                              f"{type(exc).__name__}: {exc} (start a cluster with "
                              "`ray start --head`, or leave --address out for a local Ray)"
                              ) from exc



class RayTaskExecutor(concurrent.futures.Executor):
    """Each ``submit`` a Ray task (``ray.remote(fn)``) on the cluster at ``address`` (the
    sweeps' ``--address``: ``auto``, ``HOST:PORT``, ``ray://HOST:PORT``; ``None`` or
    ``local``: a Ray started here); ``shutdown`` disconnects. A task's exception is raised by
    its future's ``result()``, as a process pool's."""

    def __init__(self, address: str | None = None, num_cpus_per_task: float = 1.0) -> None:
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
